"""comanip: co-simulate, design and exchange the human-robot co-manipulation scheme.

The command line (``comanip``, also ``python -m comanip``).  Each
command lives in its own module of this package with ``add_parser(subparsers,
name, help)``: ``build``, ``run`` (with ``plots``, the figures), ``info``,
``ssp``, ``design``, ``target``.  Errors a user can cause (``errors.UserError``,
``plant.validation.ParameterError``, a malformed command line) end as one line
on stderr and exit status 2, never a traceback; Ctrl-C and SIGTERM exit with
128 + the signal's number (130, 143).
"""

import argparse
import importlib
import signal
import sys

from .errors import Interrupted, OneLineParser

__all__ = ["main", "build_parser", "COMMANDS"]

# command -> (its module, one line of help)
COMMANDS = {
    "build": ("comanip.orchestrator.cli.build", "build the plant, human and controller FMUs"),
    "run": ("comanip.orchestrator.cli.run", "co-simulate the system (default: the paper scenario, both modes)"),
    "info": ("comanip.orchestrator.cli.info", "list a component's parameters, inputs, outputs and capabilities"),
    "ssp": ("comanip.orchestrator.cli.ssp", "SSP archives: pack, validate, unpack, repack"),
    "design": ("comanip.orchestrator.cli.design", "LMI analysis/synthesis of the estimator, sampling and cycle checks"),
    "target": ("comanip.orchestrator.cli.target", "serve the controller to a hardware-in-the-loop bridge"),
    "sweep": ("comanip.orchestrator.cli.sweep", "robustness studies: many co-simulations over a spec's axes, on Dask"),
}


class _Version(argparse.Action):
    """--version: comanip's version and git commit, worked out only when asked for (it calls git)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, help="print comanip's version (and git commit) and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from ..session.provenance import version_text

        print(version_text())
        parser.exit(0)


def build_parser():
    parser = OneLineParser(prog="comanip", description=__doc__.splitlines()[0],
                           epilog="Each command has its own --help, e.g. comanip run --help.")
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        importlib.import_module(module).add_parser(sub, name, help_text)
    return parser


def _terminate(signum, frame):
    raise Interrupted(signum)


def main(argv=None):
    """The ``comanip`` command; returns its exit status.  One signal rule for every command: Ctrl-C exits 130,
    SIGTERM 143 (a command that must stop at a safe point installs its own handlers, ``stops.StopRequests``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread (a test calling main in a thread)
        pass
    try:
        return _main(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv):
    command = argv[0] if argv and not argv[0].startswith("-") else None
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        args.argv = argv
        if not getattr(args, "func", None):
            parser.print_help()
            return 0 if args.command is None else 2
        command = args.command
        try:
            return args.func(args) or 0
        except Exception as exc:  # one mapping of exceptions to exit statuses: comanip.command.exit_status
            from comanip.command import error_text, exit_status

            status = exit_status(exc)
            if status is None:
                raise  # a bug: its traceback shows
            from ..system.names import escaped

            print(f"comanip {command}: error: {escaped(error_text(exc))}", file=sys.stderr)
            return status
    except KeyboardInterrupt as exc:  # errors.Interrupted (SIGTERM, SIGINT) or Ctrl-C's own KeyboardInterrupt
        signum = getattr(exc, "signum", signal.SIGINT)
        name = "SIGTERM" if signum == signal.SIGTERM else "SIGINT"
        print(f"comanip{' ' + command if command else ''}: interrupted by {name} (nothing written)", file=sys.stderr)
        return 128 + signum
