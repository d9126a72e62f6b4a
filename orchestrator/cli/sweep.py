"""``comanip sweep SPEC``: many co-simulations over the axes of a spec (TOML), on Dask, into one table.

``comanip sweep plot TABLE``: its figures (heat maps, curves with bands, the
stability boundary).  The spec format, the table's columns and the execution
(LocalCluster, ``--scheduler``, recycling, resume): docs/sweep.md.
"""

import argparse
import sys
from pathlib import Path

from .errors import UserError

__all__ = ["add_parser", "run"]


PLOT_USAGE = "comanip sweep plot TABLE [--metric NAME]... [--x AXIS] [--y AXIS] [--figure FILE]"
PLOT_DESCRIPTION = ("Draw a sweep's table (.parquet, or the journal .partial.jsonl of an unfinished sweep): heat "
                    "maps over two axes, curves with bands over one, the classes and the stability boundary "
                    "(docs/sweep.md, \"Figures\").")


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=__doc__, add_help=False,
                       usage="comanip sweep SPEC [options]\n       comanip sweep plot TABLE [plot options]\n"
                             "       comanip sweep --example [--out FILE]")
    p.add_argument("-h", "--help", action=_Help, help="show this help message and exit (after plot: the plot's)")
    p.add_argument("spec", metavar="SPEC", type=Path, nargs="?", help="the sweep spec (TOML; docs/sweep.md), or 'plot'")
    p.add_argument("--example", action="store_true",
                   help="print the worked example spec (docs/sweep.md: 49 points), or write it to --out FILE")
    p.add_argument("table_arg", metavar="TABLE", nargs="?", type=Path, help="after plot: the table to draw")
    g = p.add_argument_group("running a sweep")
    g.add_argument("--out", type=Path, default=None, metavar="TABLE",
                   help="the table (Parquet; default: results/<spec name>.parquet); with --example the spec file")
    g.add_argument("--csv", action="store_true", help="also write the table as CSV beside it")
    g.add_argument("--resume", action="store_true",
                   help="compute only the points the table or its journal lacks (or that failed)")
    g.add_argument("--overwrite", action="store_true", help="start again, removing an existing table and journal")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core)")
    g.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on this existing Dask cluster instead of a local one")
    g.add_argument("--in-process", action="store_true",
                   help="the in-process closed loop instead of the FMUs and the master (comanip's system only)")
    g.add_argument("--recycle-after", type=int, default=None, metavar="N",
                   help="restart a worker process after N points (default 50; 0: never)")
    g.add_argument("--ssp", type=Path, default=None, metavar="FILE", help="this .ssp or .ssd instead of the spec's")
    g.add_argument("--native", action="store_true",
                   help="comanip's own system with the native C twins of its FMUs (docs/native-twins.md)")
    g.add_argument("--loop", choices=("python", "compiled"), default=None,
                   help="the master's step loop (default: the spec's loop, else compiled where every FMU is native)")
    g.add_argument("--ssv", action="append", default=[], type=Path, metavar="FILE",
                   help="apply this parameter set after the spec's (repeatable)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar (it shows on a terminal only)")
    _add_plot_options(p.add_argument_group("comanip sweep plot TABLE"))
    p.set_defaults(func=run)


def _add_plot_options(g):
    """The options of ``comanip sweep plot TABLE`` (in the sweep's parser, and in the plot's own help)."""
    g.add_argument("--metric", action="append", default=[], metavar="NAME",
                   help="metric to draw (repeatable; default: amplification, peak_F_H); a per-axis metric "
                        "draws its x and y panels")
    g.add_argument("--x", default=None, metavar="AXIS", help="the axis across (default: the first)")
    g.add_argument("--y", default=None, metavar="AXIS", help="the axis up (default: the second, if any)")
    g.add_argument("--figure", type=Path, default=None, metavar="FILE",
                   help="the figure (PNG; default: beside the table, <table name>.png)")


class _Help(argparse.Action):
    """-h/--help: the sweep's help, or after ``plot`` (``comanip sweep plot --help``) the plot's alone."""

    def __init__(self, option_strings, dest, **kwargs):
        kwargs.pop("nargs", None)
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        if str(getattr(namespace, "spec", None)) == "plot":
            parser = type(parser)(prog="comanip sweep plot", usage=PLOT_USAGE, description=PLOT_DESCRIPTION)
            parser.add_argument("table", metavar="TABLE", help="the sweep's table (.parquet or .partial.jsonl)")
            _add_plot_options(parser)
        parser.print_help()
        parser.exit()


def run(args):
    if args.example:
        return _example(args)
    if args.spec is None:
        raise UserError("comanip sweep SPEC: the spec (TOML) is missing; comanip sweep --example prints a worked one")
    if str(args.spec) == "plot":
        return _plot(args)
    if args.table_arg is not None:
        raise UserError(f"unexpected argument {args.table_arg} (comanip sweep SPEC [options] runs a sweep, "
                        "comanip sweep plot TABLE draws one)")
    return _sweep(args)


def _example(args):
    """The worked example spec, installed with comanip: on stdout, or as the new file ``--out``."""
    from ..files import describe, write_atomic
    from ..sweep.spec import EXAMPLE_SPEC

    if args.spec is not None:
        raise UserError(f"--example takes no SPEC (got {args.spec}); --out FILE writes the example there")
    text = EXAMPLE_SPEC.read_text(encoding="utf-8")
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:  # a new file only: an existing one (or a link, a folder) is refused, one line (files.WriteRefused)
        write_atomic(args.out, text.encode("utf-8"), replace=False)
    except OSError as exc:
        raise UserError(f"--out {args.out}: {describe(exc)}") from None
    print(f"spec: {args.out} (comanip sweep {args.out} runs it)")
    return 0


def _sweep(args):
    from ..sweep.request import CLI_NAMES, sweep_options
    from ..sweep.runner import SweepError, run_sweep
    from ..sweep.spec import SpecError, load_spec

    options = sweep_options(args.spec, out=args.out, csv=args.csv, resume=args.resume, overwrite=args.overwrite,
                            workers=args.workers, scheduler=args.scheduler, in_process=args.in_process,
                            native=args.native, loop=args.loop, recycle_after=args.recycle_after, ssp=args.ssp,
                            ssv=args.ssv, progress=False if args.no_progress else None, names=CLI_NAMES)
    table = options.table
    try:
        spec = load_spec(args.spec)
        summary = run_sweep(spec, options)
    except SpecError as exc:
        raise UserError(str(exc)) from None
    except SweepError as exc:
        print(f"comanip sweep: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (errors.Interrupted with its signal)
        from ..sweep.table import paths_for

        journal = paths_for(table)[1]
        signum = getattr(exc, "signum", 2)
        if not journal.exists():  # stopped before any point finished: the journal of no point was removed
            print(f"comanip sweep: interrupted by {'SIGTERM' if signum == 15 else 'SIGINT'} before any point "
                  "finished (nothing written)", file=sys.stderr)
            return 128 + signum
        print(f"comanip sweep: interrupted by {'SIGTERM' if signum == 15 else 'SIGINT'}; the points finished so far "
              f"are in {journal}: 'comanip sweep {args.spec} --resume"
              + (f" --out {table}" if args.out else "") + "' computes the rest", file=sys.stderr)
        return 128 + signum
    s = summary
    extra = ""
    if s["todo"]:
        extra = (f" ({s['computed']} computed in {s.get('wall_s', 0.0):.1f} s by {s.get('workers', 0)} worker "
                 f"processes, {s.get('restarts', 0)} recycled, {s.get('retries', 0)} retried)")
    else:
        extra = " (nothing to compute)"
    classes = ", ".join(f"{n} {c}" for c, n in s["classes"].items())
    print(f"sweep: {s['points']} points: {classes}{extra}")
    print(f"table: {s['table']}" + (f" and {s['csv']}" if s["csv"] else ""))
    if s["failed"]:
        print(f"comanip sweep: error: {s['failed']} points failed twice (status 'failed', see their message); "
              "--resume runs them again", file=sys.stderr)
        return 1
    return 0


def _plot(args):
    from ..sweep.plot import PlotError, plot_table
    from ..sweep.table import TableError

    if args.table_arg is None:
        raise UserError("comanip sweep plot TABLE: the table (.parquet, or a journal .partial.jsonl) is missing")
    if args.table_arg.suffix != ".jsonl":
        from ..sweep.request import require

        require("pyarrow")
    try:
        path = plot_table(args.table_arg, metrics=args.metric or None, x=args.x, y=args.y, out=args.figure)
    except (PlotError, TableError) as exc:
        raise UserError(str(exc)) from None
    print(f"figure: {path}")
    return 0
