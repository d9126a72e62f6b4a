"""comanip info: what a component's FMU offers, as its model description declares it.

  comanip info                          every component of the paper system (ssp/comanip.ssd)
  comanip info Controller               one component of it
  comanip info ~/.cache/comanip/fmus/ComanipPlant.fmu
  comanip info --ssp other.ssp [COMPONENT]
  comanip info Controller --json        one JSON object

For each FMU: its model, FMI version and generating tool; its capabilities (the FMI
co-simulation flags: variable communication step, FMU state, ...) and the platforms it
has binaries for; its default experiment; every parameter with its type, default (start
value), unit, declared range [min, max] and description; every input (with its start
value) and output.  For a component of a system, the value the system's parameter sets
give a parameter stands beside the FMU's default, and the inputs the system connects are
marked.  These are the names `comanip run --set Component.parameter=value` takes.
"""

import sys
from pathlib import Path

from .errors import HelpFormatter

__all__ = ["add_parser"]


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("target", nargs="?", default=None, metavar="FMU|COMPONENT",
                   help="an .fmu file, or the name of a component of the system (default: every component)")
    p.add_argument("--ssp", type=Path, default=None, metavar="FILE",
                   help="the system (.ssp archive or .ssd) whose components to describe (default: ssp/comanip.ssd)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=run)


def run(args):
    from ..scenario.info import describe, describe_text
    from .run import _say_building

    described = describe(args.target, args.ssp, on_build=_say_building)
    if args.json:
        from ..cosim.metrics import json_text

        sys.stdout.write(json_text({"components": [{"component": c, **d} for c, d in described]}))
    else:
        print("\n\n".join(describe_text(c, d) for c, d in described))
    return 0
