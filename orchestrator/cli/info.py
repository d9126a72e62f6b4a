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
import textwrap
from pathlib import Path

from .errors import HelpFormatter

__all__ = ["add_parser", "text_of"]


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("target", nargs="?", default=None, metavar="FMU|COMPONENT",
                   help="an .fmu file, or the name of a component of the system (default: every component)")
    p.add_argument("--ssp", type=Path, default=None, metavar="FILE",
                   help="the system (.ssp archive or .ssd) whose components to describe (default: ssp/comanip.ssd)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=run)


def _range(e):
    lo, hi = e["min"], e["max"]
    if lo is None and hi is None:
        return ""
    if lo is not None and hi is not None:
        return f"[{lo:g}, {hi:g}]"
    return f">= {lo:g}" if lo is not None else f"<= {hi:g}"


def _value(x):
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "true" if x else "false"
    return f"{x:g}" if isinstance(x, float) else str(x)


def _table(rows, header):
    widths = [max(len(header[i]), *(len(r[i]) for r in rows)) for i in range(len(header) - 1)]
    lines = ["    " + "  ".join(h.ljust(w) for h, w in zip(header, widths)) + "  " + header[-1]]
    for r in rows:
        lines.append("    " + "  ".join(c.ljust(w) for c, w in zip(r, widths)) + "  " + r[-1])
    return lines


def text_of(component, d):
    head = f"{component}: {d['fmu']}" if component else d["fmu"]
    lines = [head, f"  model {d['model_name']} (FMI {d['fmi_version']} {', '.join(d['interfaces'])}, "
                   f"{d['generation_tool'] or 'unknown tool'})"]
    if d["description"]:
        lines.append(f"  {d['description']}")
    caps = ", ".join(f"{k} {_value(v) if not isinstance(v, bool) else ('yes' if v else 'no')}"
                     for k, v in d["capabilities"].items() if v is not None)
    lines += textwrap.wrap(f"capabilities: {caps}", 100, initial_indent="  ", subsequent_indent="    ")
    lines.append(f"  platforms: {', '.join(d['platforms']) or 'none'} "
                 f"({'runs on' if d['runs_on_this_host'] else 'no binary for'} this host)")
    de = d["default_experiment"]
    if de:
        lines.append(f"  default experiment: {_value(de['start_time_s'])} to {_value(de['stop_time_s'])} s, "
                     f"step {_value(de['step_size_s'])} s")
    system_col = any("system_value" in e for e in d["parameters"])
    lines.append(f"  parameters ({len(d['parameters'])}):")
    if d["parameters"]:
        header = ["name", "type", "default", *(["system"] if system_col else []), "unit", "range", "description"]
        rows = [[e["name"], e["type"], _value(e["start"]),
                 *([_value(e["system_value"]) if "system_value" in e else ""] if system_col else []),
                 e["unit"] or "", _range(e),
                 (e["description"] or "") + ("" if e["variability"] != "tunable" else " (tunable during a run)")]
                for e in d["parameters"]]
        lines += _table(rows, header)
    for kind in ("inputs", "outputs"):
        lines.append(f"  {kind} ({len(d[kind])}):")
        if d[kind]:
            header = ["name", "type", "start", "unit", "description"]
            rows = [[e["name"], e["type"], _value(e["start"]), e["unit"] or "",
                     (e["description"] or "") + (" (connected)" if e.get("connected") else "")] for e in d[kind]]
            lines += _table(rows, header)
    return "\n".join(lines)


def run(args):
    from ..scenario.info import describe
    from .run import _say_building

    described = describe(args.target, args.ssp, on_build=_say_building)
    if args.json:
        from ..cosim.metrics import json_text

        sys.stdout.write(json_text({"components": [{"component": c, **d} for c, d in described]}))
    else:
        print("\n\n".join(text_of(c, d) for c, d in described))
    return 0
