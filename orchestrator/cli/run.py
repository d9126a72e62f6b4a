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

import math
import os
import sys
from pathlib import Path

from ..errors import PARAMETER, SimulationError
from ..scenario import RunRequest, make_plan, open_system
from ..scenario.plan import check_request
from ..scenario.run import cycle_settings, master_options
from .errors import HelpFormatter, Interrupted, UserError, busy
from .outputs import FIGURES, RECORD, OutputFolder, partial_name
from .stops import StopRequests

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


def check_real_time_options(args):
    """--late-budget, --cpu and --rt-priority need --real-time and must be sane; UserError otherwise."""
    given = [name for name, v in (("--late-budget", args.late_budget), ("--cpu", args.cpu),
                                  ("--rt-priority", args.rt_priority)) if v is not None]
    if given and not args.real_time:
        raise UserError(f"{given[0]}: only with --real-time")
    if args.late_budget is not None and not (math.isfinite(args.late_budget) and args.late_budget > 0):
        raise UserError(f"--late-budget {args.late_budget!r}: must be a finite number of seconds > 0")
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(os.cpu_count() or 1))
    if args.cpu is not None and args.cpu not in cpus:
        raise UserError(f"--cpu {args.cpu}: not a CPU this process may use ({', '.join(map(str, cpus))})")
    if args.rt_priority is not None and not 1 <= args.rt_priority <= 99:
        raise UserError(f"--rt-priority {args.rt_priority}: must be an integer in [1, 99] (SCHED_FIFO)")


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
    """On a terminal, say that comanip's FMUs are about to be built (a few seconds) when they are missing or stale."""
    if not sys.stderr.isatty():
        return
    from ..fmu_build import DEFAULT_FMU_DIR, FMU_SPECS, _stamp_of, content_hash, find_fmu

    stale = []
    for comp in system.components.values():
        if (Path(system.base_dir or ".") / comp.source).exists():
            continue
        source = Path(comp.source)
        stem, fmi = source.stem, 3 if source.parent.name == "fmi3" else 2
        native = "native" in source.parts  # resources/native[/fmi3]/<name>.fmu: the C twins (their own hash)
        if stem in FMU_SPECS:
            built = find_fmu(system.base_dir, comp.source, build=False)
            if native:
                from ..native_build import content_hash as native_hash

                wanted = native_hash(stem, fmi)
            else:
                wanted = content_hash(FMU_SPECS[stem], fmi)
            if built is None or _stamp_of(built) != wanted:
                stale.append(f"the native {stem}" if native else stem)
    if stale:
        busy(f"building {', '.join(stale)} ({DEFAULT_FMU_DIR}, a few seconds) ...")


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
    request = request_of(args)
    check_request(request)
    check_real_time_options(args)
    if args.output_file is not None:
        out_dir = args.output_file.parent
        if args.out is not None and Path(os.path.abspath(args.out)) != Path(os.path.abspath(out_dir)):
            raise UserError(f"--output-file {args.output_file} and --out {args.out}: the CSV and metrics.json go "
                            "into one folder; give one of them")
        out = OutputFolder(out_dir, "--output-file", args.output_file)
    else:
        out = OutputFolder(args.out if args.out is not None else Path("results"))
    out.check()
    with StopRequests() as stops, open_system(args.ssp, hil=args.hil, native=native_of(args)) as opened:
        show, ssd_shown = opened.show, opened.shown
        try:
            plan = make_plan(request, opened, on_build=_say_building)
        except UserError as exc:
            raise UserError(show(str(exc))) from None
        stops.check()
        out.claim(output_names(plan, args), input_files(plan, args, show))
        for note in plan.notes:
            print(f"note: {note}")
        out.create()
        try:
            return Session(args, plan, out, stops, show, ssd_shown).execute()
        finally:
            out.abandon()  # a run that wrote nothing (refused at set-up, a full disk) leaves no empty folder


def _short(v):
    return f"{v:.6g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)


def non_default_values(plan, applied):
    """{'C.name': value} of the values applied that differ from their FMU's start value."""
    from ..scenario.values import start_value

    out = {}
    for key, a in applied.items():
        comp, _, name = key.partition(".")
        fmu = plan.fmus.get(comp)
        v = fmu.variables.get(name) if fmu is not None else None
        if v is not None and a["value"] != start_value(v):
            out[key] = a["value"]
    return out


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
    return lines


def output_names(plan, args):
    """The names this run may write in its folder: metrics.json, each mode's CSV and partial CSV, the figures.

    UserError if --output-file names one of the others (its CSV would replace the run's metrics.json or a figure).
    """
    csvs = [n for m in plan.modes for n in (plan.csv_names[m], partial_name(plan.csv_names[m]))]
    others = [RECORD, *([] if args.no_plots else FIGURES)]
    if args.output_file is not None:
        clash = [n for n in csvs if n in (RECORD, *FIGURES)]
        if clash:
            raise UserError(f"--output-file {args.output_file}: {clash[0]} is the name of the run's "
                            f"{'record' if clash[0] == RECORD else 'figure'}: give the CSV another name")
    return csvs + others


def input_files(plan, args, show):
    """(how the run names it, path) of every file the run reads: the system, its parameter sets, --ssv, the FMUs."""
    system = plan.system
    base = Path(system.base_dir or ".")
    files = [(f"--ssp {args.ssp}", args.ssp)] if args.ssp is not None else []
    if system.ssd_path is not None:
        files.append((f"the system {show(str(system.ssd_path))}", system.ssd_path))
    files += [(f"its parameter set {show(str(base / s))}", base / s) for s in system.parameter_sources]
    files += [(f"--ssv {p}", p) for p in plan.ssv_files]
    files += [(f"the FMU {f.shown}", f.path) for f in plan.fmus.values()]
    return files


class Session:
    """One ``comanip run``: its modes in turn, then the figures; metrics.json after every change of state."""

    def __init__(self, args, plan, out, stops, show, ssd_shown):
        from . import provenance as pv

        self.args, self.plan, self.out, self.stops, self.show = args, plan, out, stops, show
        self.results, self.metrics, self.applied = {}, {}, {}
        system = plan.system
        base = Path(system.base_dir or ".")
        archive = args.ssp if args.ssp is not None and args.ssp.suffix.lower() == ".ssp" else None
        self.provenance = {
            "run_id": pv.new_run_id(),
            "status": "running",
            "started": pv.now(),
            "ended": None,
            "comanip": {"version": pv.comanip_version(), "git": pv.git_commit()},
            "command": ["comanip", *getattr(args, "argv", sys.argv[1:])],
            "cwd": os.getcwd(),
            "system": {"file": ssd_shown, "name": system.name, "archive": str(archive) if archive else None,
                       "sha256": pv.sha256(archive if archive else system.ssd_path),
                       "parameter_sets": [{"file": show(str(base / s)), "sha256": pv.sha256(base / s)}
                                          for s in system.parameter_sources]},
            "ssv": [{"file": str(p), "sha256": pv.sha256(p)} for p in plan.ssv_files],
            "experiment": {"start_time_s": plan.start, "stop_time_s": plan.stop, "step_size_s": plan.step,
                           "steps": plan.n_steps, "scheme": plan.scheme, "output_every_steps": plan.every,
                           "output_interval_s": plan.every * plan.step, "real_time": bool(args.real_time)},
            "modes": list(plan.modes),
            "fmus": {comp: {"file": f.shown, "sha256": pv.sha256(f.path), "model_name": f.md.modelName,
                            "model_identifier": f.md.coSimulation.modelIdentifier, "guid": f.md.guid,
                            "fmi_version": f.md.fmiVersion, "generation_tool": f.md.generationTool,
                            # the native C twins need no execution tool; pythonfmu's FMUs need Python
                            "implementation": "Python (pythonfmu)" if f.md.coSimulation.needsExecutionTool
                            else "native C"}
                     for comp, f in plan.fmus.items()},
            "parameters": self.applied,
            "notes": list(plan.notes),
            "figures_skipped": {},
            "files": [],
            "host": pv.host_info(),
        }

    # ------------------------------------------------------------------ state
    def write_metrics(self, status):
        from ..cosim.metrics import json_text
        from . import provenance as pv

        self.provenance["status"] = status
        if status != "running":
            self.provenance["ended"] = pv.now()
        self.provenance["files"] = self.out.file_records()  # name, size, SHA-256: what a later run may remove
        doc = {**self.metrics, "provenance": self.provenance}
        with self.stops.shielded():
            self.out.write("metrics.json", json_text(doc))

    def context(self):
        """What was run, for the figures' captions: scheme, modes, every parameter off its FMU's default."""
        changed = {}
        for mode in self.plan.modes:
            for key, value in non_default_values(self.plan, self.applied.get(mode, {})).items():
                if key != self.plan.mode_key:
                    changed[key] = value
        parts = [f"{self.plan.scheme} scheme", "modes " + ", ".join(self.plan.modes),
                 f"h = {self.plan.step:g} s, {self.plan.stop - self.plan.start:g} s"]
        parts.append("parameters off the FMUs' defaults: " + (", ".join(f"{k} = {_short(v)}" for k, v in
                                                                       sorted(changed.items())) or "none"))
        return "; ".join(parts)

    def cycle_settings(self, mode):
        """(T, T0, Phi, F_max) applied in ``mode``: the controller's cycle [s], Phi, the human's saturation [N]."""
        return cycle_settings({k: a["value"] for k, a in self.applied.get(mode, {}).items()})

    # ------------------------------------------------------------------ running
    def execute(self):
        try:
            for mode in self.plan.modes:
                status = self.run_mode(mode)
                if status:
                    return status
            self.figures()
            self.stops.check()
            self.write_metrics("complete")
        except Interrupted as exc:
            return self.interrupted(exc.signum)
        print(f"metrics: {self.out.path / 'metrics.json'}")
        return 0

    def run_mode(self, mode):
        from ..cosim.master import CoSimulation
        from ..cosim.metrics import mode_metrics

        plan, args = self.plan, self.args
        options = master_options(plan, mode, real_time=args.real_time, progress=Progress(mode),
                                 late_budget=args.late_budget, cpu=args.cpu, rt_priority=args.rt_priority,
                                 loop=getattr(args, "loop", None))
        busy(f"{mode}: loading the FMUs ...")
        try:
            with self.stops.shielded():
                sim = CoSimulation(plan.system, options)
        except SimulationError as exc:
            self.stops.check()  # a signal during set-up surfaces as a failed FMU call
            if self.out.begun:  # a later mode: this run's files so far stay, marked failed
                self.write_metrics("failed")
            raise UserError(self.setup_failure(mode, exc)) from None
        try:
            self.stops.check()
            self.out.begin()
            self.applied[mode] = plan.applied(mode, getattr(sim, "applied_delays", {}))
            self.provenance.setdefault("loop", {})[mode] = sim.loop_record()
            self.write_metrics("running")
            try:
                result = sim.run()
            except SimulationError as exc:
                return self.stopped_early(mode, exc)
            result.info["real_time"] = args.real_time
            with self.stops.shielded():
                self.out.write(plan.csv_names[mode], result.csv_chunks())  # on disk before the FMUs are freed
            self.results[mode] = result
            T, T0, _, F_max = self.cycle_settings(mode)
            with self.stops.shielded():  # a signal now must not lose the numbers of a finished simulation
                m = mode_metrics(result, T, T0, F_max, every_step=plan.every == 1)
                self.metrics[mode] = {"status": "complete", "file": plan.csv_names[mode], **m}
                self.write_metrics("running")
        finally:
            with self.stops.shielded():
                sim.close()
        self.stops.check()
        skipped = m.get("not_applicable")
        if skipped and len(self.results) == 1:
            print(f"metrics not applicable: {', '.join(skipped)} (why: metrics.json, {mode}.not_applicable)")
        info = result.info
        print(f"{mode}: {self.out.path / plan.csv_names[mode]} ({info['steps']} steps, {info['wall_time_s']:.2f} s "
              f"wall, real-time factor {info['real_time_factor']:.2f})")
        for line in summary_lines(m):
            print(f"{mode}: {line}")
        return 0

    def setup_failure(self, mode, exc):
        """The one line for an FMU set-up that failed: a refused parameter names where its value came from."""
        fmu = self.plan.fmus.get(exc.component)
        if exc.kind == PARAMETER and exc.parameter and exc.call and fmu is not None:
            key = f"{exc.component}.{exc.parameter}"
            s = self.plan.settings.get(key)
            where = s.source if s is not None and s.user else self.plan.setting_of(key)
            detail = str(exc).split(" failed: ", 1)[-1]
            detail = detail.removeprefix(f"{exc.component}: ")
            return self.show(f"{where}: {detail} (refused by {fmu.shown} at initialisation)")
        prefix = f"{mode}: " if len(self.plan.modes) > 1 else ""
        return self.show(prefix + str(exc))

    def stopped_early(self, mode, exc):
        """A run that failed or was interrupted: what was simulated as <mode>.partial.csv, said in metrics.json."""
        result = exc.result
        info = result.info if result is not None else {}
        signal_name = info.get("signal")
        if signal_name:
            import signal

            self.stops.note(int(getattr(signal, signal_name)))
        name = partial_name(self.plan.csv_names[mode])
        message = self.show(str(exc))
        if result is not None:
            result = result.without_repeated_last_row()
            with self.stops.shielded():
                self.out.write(name, result.csv_chunks())
        self.metrics[mode] = {"status": "partial", "file": name if result is not None else None, "error": message,
                              "steps": int(info.get("steps", 0)),
                              "t_end_s": float(result.time[-1]) if result is not None and len(result) else None,
                              "wall_time_s": info.get("wall_time_s")}
        interrupted = bool(info.get("interrupted"))
        self.write_metrics("interrupted" if interrupted else "failed")
        saved = f"simulated so far: {self.out.path / name}" if result is not None else "nothing simulated"
        if sys.stderr.isatty():
            sys.stderr.write("\n")  # end the progress bar's line
        if interrupted:
            print(f"comanip run: {mode}: {message}; {saved}", file=sys.stderr)
            return 128 + (self.stops.received or 2)
        print(f"comanip run: error: {mode}: {message} ({saved})", file=sys.stderr)
        return 1

    def interrupted(self, signum):
        """A signal between the steps of the run (loading, writing, drawing)."""
        name = StopRequests.name(signum)
        if self.out.begun:
            try:
                self.write_metrics("interrupted")
            except (UserError, Interrupted):
                pass
            kept = ", ".join(n for n in self.out.written if n != "metrics.json") or "nothing"
            print(f"comanip run: interrupted by {name}; kept {kept} in {self.out.path} (metrics.json: interrupted)",
                  file=sys.stderr)
        else:
            print(f"comanip run: interrupted by {name} before the run started (nothing written)", file=sys.stderr)
        return 128 + signum

    def figures(self):
        if self.args.no_plots or not self.results:
            return
        from .plots import plot_all

        busy("drawing the figures ...")
        T, T0, Phi, F_max = self.cycle_settings(next(iter(self.results)))

        def save(name, data):
            with self.stops.shielded():
                self.out.write(name, data)
            self.stops.check()

        # A signal must not cut matplotlib's code short (pyparsing's half-built objects then fail in their
        # __del__ with a traceback): it is noted while a figure is drawn and acted on once it is saved (save).
        with self.stops.shielded():
            written, skipped = plot_all(self.results, save, T, T0, Phi, F_max, every_step=self.plan.every == 1,
                                        context=self.context())
        for name in written:
            print(f"figure: {self.out.path / name}")
        for name, why in skipped.items():
            print(f"figure skipped: {name}: {why}")
        self.provenance["figures_skipped"] = skipped
