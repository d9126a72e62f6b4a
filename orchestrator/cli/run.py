"""comanip run: co-simulate the system and write one CSV per mode, metrics.json and figures.

With no arguments: the paper scenario (ssp/comanip.ssd, 10 s, h = 0.1 ms, Gauss-Seidel) in both
modes, estimate/scale (es) and the compensation-only baseline (H + LC), into results/.

  comanip run                                    both modes, into results/
  comanip run --mode es --stop-time 1 --step 2e-4
  comanip run --set Controller.Phi=2 --ssv my.ssv --out out/
  comanip run --ssp other.ssp                    a system from elsewhere (runs once without Controller.mode)
  comanip run --mode es --output-file es.csv --step-size 1e-4 --start-values Controller.Phi 2
                                                 (fmpy's option names)

The output folder gets <mode>.csv (columns time [s], then Component.variable; a plain CSV that
fmpy.util.read_csv reads), metrics.json (the numbers of the README's claims, and where the run came
from: version, command, system, parameter sets, every parameter value applied, host) and the
figures.  It only ever shows the files of one run.  A run that stops early (a failing FMU,
Ctrl-C, SIGTERM) keeps what was simulated in <mode>.partial.csv; metrics.json says so.

Parameter values apply in this order: the FMUs' start values, the system's, --ssv files,
--start-values, --set.  Controller.h follows --step unless you set it; --mode sets
Controller.mode (a --set or --ssv of Controller.mode alone selects that mode).

Exit status: 0 done; 1 the simulation failed after it started; 2 a user error, one line on
stderr (an option, a file, a parameter value, also one an FMU refuses at initialisation, a
folder or disk that cannot be written); 130 Ctrl-C and 143 SIGTERM, partial results kept.
"""

import sys
from pathlib import Path

from ..scenario import RunRequest
from ..session.session import Report, Session
from .errors import HelpFormatter, UserError, busy

__all__ = ["add_parser", "Progress", "request_of"]


def add_parser(sub, name, help_text):
    p = sub.add_parser(name, help=help_text, description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("--mode", choices=("es", "baseline", "both"), default=None,
                   help="which mode(s) to run (default: both; a system without Controller.mode runs once)")
    p.add_argument("--stop-time", type=float, default=None, metavar="S",
                   help="stop time [s] (default: the system's, 10 s)")
    p.add_argument("--step", "--step-size", dest="step", type=float, default=None, metavar="H",
                   help="macro step [s] (default: the system's, 1e-4 s); the controller's h follows it")
    p.add_argument("--set", action="append", default=[], metavar="C.p=VALUE",
                   help="set parameter p of component C (repeatable), e.g. Controller.Phi=2")
    p.add_argument("--start-values", nargs="+", action="append", default=[], metavar="NAME VALUE",
                   help="fmpy's form of --set: pairs of Component.parameter and value")
    p.add_argument("--ssv", action="append", default=[], type=Path, metavar="FILE",
                   help="apply an SSP parameter set (SSV) over the system's (repeatable, in order)")
    p.add_argument("--ssp", type=Path, default=None, metavar="FILE",
                   help="run this .ssp archive or .ssd file instead of ssp/comanip.ssd")
    p.add_argument("--hil", action="store_true",
                   help="run ssp/comanip-hil.ssd: the controller through the HIL bridge (needs comanip target)")
    add_native_option(p)
    add_loop_option(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="output folder (default: results/)")
    p.add_argument("--output-file", type=Path, default=None, metavar="FILE",
                   help="the CSV of a single mode (fmpy's name); metrics.json and figures go beside it")
    p.add_argument("--output-every", type=int, default=None, metavar="N",
                   help="record every N-th macro step (default 1; the cycle metrics and two figures need 1)")
    p.add_argument("--output-interval", default=None, metavar="DURATION",
                   help="fmpy's form of --output-every: seconds between recorded rows, e.g. 1e-3 or 1ms "
                        "(a whole multiple of the step)")
    p.add_argument("--scheme", choices=("gauss-seidel", "jacobi"), default=None,
                   help="master algorithm (default: the system's, else gauss-seidel)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--real-time", action="store_true",
                   help="pace the steps to wall time: step k starts at the run's start + k h (docs/real-time.md)")
    p.add_argument("--late-budget", type=float, default=None, metavar="S",
                   help="with --real-time: a step that starts later than this [s] is an overrun (default: one step)")
    p.add_argument("--cpu", type=int, default=None, metavar="N",
                   help="with --real-time: pin the run to CPU N (an isolated core gives the best figures)")
    p.add_argument("--rt-priority", type=int, default=None, metavar="P",
                   help="with --real-time: SCHED_FIFO priority 1..99, where permitted (else a note, and it runs)")
    p.set_defaults(func=run)


def add_native_option(p):
    """``--native [COMPONENT ...]``: comanip's own system with the native C twins of its FMUs (all, or those named)."""
    p.add_argument("--native", nargs="*", action="extend", default=None, metavar="COMPONENT",
                   help="the native C twins of comanip's FMUs (docs/native-twins.md) instead of the pythonfmu ones: "
                        "for every component, or only those named (e.g. --native Controller)")


def add_loop_option(p):
    """``--loop python|compiled``: the master's step loop (docs/design.md, "The stepping loop")."""
    p.add_argument("--loop", choices=("python", "compiled"), default=None,
                   help="the master's step loop: compiled (C) or python (default: compiled where every FMU is "
                        "native, else python; metrics.json's provenance names the loop that ran)")


def native_of(args):
    """What ``open_system``'s ``native`` takes from ``--native``: False, True (all) or the component names."""
    native = getattr(args, "native", None)
    return False if native is None else (list(native) if native else True)


class Progress:
    """A one-line progress bar on stderr when it is a terminal; silent otherwise."""

    def __init__(self, label, stream=None):
        # (stderr as it is now, not as it was when this module was imported: a test's capture may have closed that)
        self.label, self.stream = label, sys.stderr if stream is None else stream
        self.enabled = self.stream.isatty()

    def __call__(self, k, n):
        if not self.enabled:
            return
        frac = k / n if n else 1.0
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r{self.label:<9} [{bar:<30}] {100 * frac:5.1f}%")
        if k >= n:
            self.stream.write("\n")
        self.stream.flush()


# ------------------------------------------------------------------------------- the system


def _say_building(system):
    """On a terminal, build comanip's missing or stale FMUs of the system one at a time, a line for each
    (``building ComanipPlant (FMI 2.0) ... 4.1 s``); the run's own lookup then finds them up to date.  Elsewhere
    (no terminal) this does nothing: the lookup builds them silently."""
    if not sys.stderr.isatty():
        return
    from ..fmu_build import FMI3_MODELS, FMU_SPECS, _repository_system

    if not _repository_system(system.base_dir):  # any other system brings its FMUs: nothing is built for it
        return
    kinds = set()  # (fmi, native) of the sets of comanip FMUs the system's components come from
    for comp in system.components.values():
        source = Path(comp.source)
        if source.suffix != ".fmu" or source.stem not in FMU_SPECS or (Path(system.base_dir or ".") / source).exists():
            continue
        kinds.add((3 if source.parent.name == "fmi3" else 2, "native" in source.parts))
    for fmi, native in sorted(kinds):
        names = FMI3_MODELS if native or fmi == 3 else tuple(FMU_SPECS)
        for name in names:  # what the lookup would build: every FMU of that set (fmu_paths, native_fmu_paths)
            _build_one(name, fmi, native)


def _build_one(name, fmi, native):
    """Build one of comanip's FMUs if it is missing or stale, saying so on stderr (a terminal) with its duration."""
    import time

    from ..fmu_build import DEFAULT_FMU_DIR, FMU_SPECS, build_fmu, fmi_dir

    label = f"{'the native ' if native else ''}{name} (FMI {fmi}.0)"
    if native:
        from ..native_build import build_native_fmu, build_report, content_hash, native_dir

        folder = native_dir(None, fmi)
        if build_report(folder / f"{name}.fmu").get("hash") == content_hash(name, fmi):
            return
        build = lambda: build_native_fmu(name, folder, fmi)  # noqa: E731
    else:
        from ..fmu_build import _stamp_of, content_hash

        folder = fmi_dir(DEFAULT_FMU_DIR, fmi)
        target = folder / f"{name}.fmu"
        if target.exists() and _stamp_of(target) == content_hash(FMU_SPECS[name], fmi):
            return
        build = lambda: build_fmu(FMU_SPECS[name], folder, fmi=fmi)  # noqa: E731
    sys.stderr.write(f"building {label} into {folder} ... ")
    sys.stderr.flush()
    began = time.monotonic()
    try:
        build()
    finally:  # the line ends, also before the error a failed build reports
        sys.stderr.write(f"{time.monotonic() - began:.1f} s\n")
        sys.stderr.flush()


# ------------------------------------------------------------------------------- the run


def request_of(args):
    """The library's RunRequest of ``comanip run``'s options."""
    pairs = []
    for given in args.start_values:  # fmpy's form: --start-values NAME VALUE [NAME VALUE ...]
        if len(given) % 2:
            raise UserError(f"--start-values {' '.join(given)}: expected pairs NAME VALUE")
        pairs += list(zip(given[::2], given[1::2]))
    return RunRequest(mode=args.mode, stop_time=args.stop_time, step=args.step, scheme=args.scheme,
                      ssv=list(args.ssv), start_values=pairs, set=list(args.set), output_every=args.output_every,
                      output_interval=args.output_interval, output_file=args.output_file)


def run(args):
    """``comanip run``: the library's session (``orchestrator.session``) of the options, its report printed."""
    out = args.out if args.out is not None or args.output_file is not None else Path("results")
    runtime = {"real_time": args.real_time, "late_budget": args.late_budget, "cpu": args.cpu,
               "rt_priority": args.rt_priority, "loop": args.loop}
    command = ["comanip", *getattr(args, "argv", sys.argv[1:])]
    outcome = Session(request_of(args), ssp=args.ssp, hil=args.hil, native=native_of(args), out=out,
                      plots=not args.no_plots, runtime=runtime, command=command, report=Console(), signals=True).run()
    if outcome.status == "interrupted":
        return 128 + int(outcome.signum)
    return 0 if outcome.status == "complete" else 1


def _pair(values, digits=3):
    def one(v):
        if v is None:
            return "-"
        text = f"{v:.{digits}f}"
        return text[1:] if text.startswith("-") and float(text) == 0 else text  # no "-0.000"

    return " / ".join(one(v) for v in values)


def summary_lines(m):
    """The console's lines of a mode's metrics: felt and commanded amplification, lateness of a paced run."""
    lines = []
    felt, commanded = m.get("amplification_felt"), m.get("amplification_commanded")
    if felt is not None or commanded is not None:
        lines.append(f"amplification x / y (per-cycle median): felt {_pair(felt or (None, None))} (the arm on the "
                     f"load), commanded {_pair(commanded or (None, None))} (F_R)")
    if "steps_over_budget" in m:
        p999 = m.get("lateness_p999_s")
        lines.append(f"real time: {m['steps_over_budget']} of {m['steps']} steps later than "
                     f"{m.get('late_budget_s', 0.0) * 1e6:g} us, p99.9 lateness "
                     + ("-" if p999 is None else f"{p999 * 1e6:.1f} us"))
    lines += [f"real time: note: {note}" for note in m.get("real_time_notes", [])]
    return lines


class Console(Report):
    """The session's report on the console: results on stdout, progress and errors on stderr."""

    def busy(self, text):
        busy(text)

    def building(self, system):
        _say_building(system)

    def progress(self, mode):
        return Progress(mode)

    def note(self, text):
        print(f"note: {text}")

    def mode_done(self, mode, path, result, metrics, first):
        skipped = metrics.get("not_applicable")
        if skipped and first:
            print(f"metrics not applicable: {', '.join(skipped)} (why: metrics.json, {mode}.not_applicable)")
        info = result.info
        print(f"{mode}: {path} ({info['steps']} steps, {info['wall_time_s']:.2f} s wall, real-time factor "
              f"{info['real_time_factor']:.2f})")
        for line in summary_lines(metrics):
            print(f"{mode}: {line}")

    def stopped(self, mode, message, partial, interrupted):
        saved = f"simulated so far: {partial}" if partial is not None else "nothing simulated"
        if sys.stderr.isatty():
            sys.stderr.write("\n")  # end the progress bar's line
        if interrupted:
            print(f"comanip run: {mode}: {message}; {saved}", file=sys.stderr)
        else:
            print(f"comanip run: error: {mode}: {message} ({saved})", file=sys.stderr)

    def interrupted(self, signal_name, kept, folder):
        if kept is None:
            print(f"comanip run: interrupted by {signal_name} before the run started (nothing written)",
                  file=sys.stderr)
        else:
            print(f"comanip run: interrupted by {signal_name}; kept {', '.join(kept) or 'nothing'} in {folder} "
                  "(metrics.json: interrupted)", file=sys.stderr)

    def figures(self, paths, skipped):
        for path in paths:
            print(f"figure: {path}")
        for name, why in skipped.items():
            print(f"figure skipped: {name}: {why}")

    def done(self, record):
        print(f"metrics: {record}")
