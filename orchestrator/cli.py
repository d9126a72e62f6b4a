"""comanip: co-simulate, design and exchange the human-robot co-manipulation scheme.

Each command lives in its own module with ``add_parser(subparsers)``; errors a
user can cause end as one line on stderr and exit status 2, never a traceback.
"""

import argparse
import importlib
import sys

from .errors import UserError

__all__ = ["main", "UserError"]

COMMANDS = {
    "build": ("orchestrator.cli_build", "build the plant, human and controller FMUs"),
    "run": ("orchestrator.cli_run", "co-simulate the system (default: the paper scenario, both modes)"),
    "ssp": ("orchestrator.cli_ssp", "pack and validate SSP archives"),
    "design": ("orchestrator.cli_design", "LMI analysis/synthesis of the estimator, sampling and cycle checks"),
    "target": ("orchestrator.cli_target", "serve the controller to a hardware-in-the-loop bridge"),
}


def build_parser():
    parser = argparse.ArgumentParser(prog="comanip", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            sub.add_parser(name, help=help_text + " (not available in this version)")
            continue
        mod.add_parser(sub, name, help_text)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0 if args.command is None else 2
    from plant.validation import ParameterError

    try:
        return args.func(args) or 0
    except (UserError, ParameterError) as exc:
        print(f"comanip {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"comanip {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
