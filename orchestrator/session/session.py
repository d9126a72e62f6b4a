"""The run as a library session: one home for everything a run owns (docs/design.md, "The run session").

``Session(request, ...).run()`` is one run from start to end, for every caller: ``comanip run`` (with an
output folder, the signals handled, a ``Report`` that prints), ``comanip.simulate`` (no folder, silent) and,
through ``run_mode``, the sweep's workers.  It owns

* checking the request (``scenario.plan.check_request``, the real-time settings: ``check_real_time_options``);
* the output folder (``outputs.OutputFolder``: check, claim, create, commit, abandon) when there is one;
* the per-mode loop (``run_mode``, the one place a co-simulation is loaded, run and freed);
* the metrics (``scenario.run.run_metrics``) and the provenance (``provenance``) of metrics.json;
* partial results and what is kept on failure or on a signal (``stops.StopRequests``): what was simulated as
  ``<mode>.partial.csv``, metrics.json saying so; without a folder, the error with its partial ``result``;
* the figures (``plots.plot_all``).

It returns an ``Outcome`` whose ``status`` is 'complete', 'failed' or 'interrupted'; a user's
error (a value, a file, a folder) is a ``UserError`` before anything is written.
"""

import contextlib
import math
import os
import signal
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import PARAMETER, Interrupted, SimulationError, UserError
from . import provenance as pv
from .outputs import FIGURES, RECORD, OutputFolder, partial_name
from .stops import StopRequests

__all__ = ["Session", "Outcome", "Report", "run_mode", "check_real_time_options", "non_default_values", "output_names"]


@dataclass
class Outcome:
    """What a run returns (``Session.run``, ``comanip.simulate``): per mode ('es', 'baseline', or 'run'), the
    result, metrics and values applied; the run's status and provenance."""

    plan: object
    results: dict = field(default_factory=dict)  # mode -> cosim.results.Result
    metrics: dict = field(default_factory=dict)  # mode -> metrics.json's numbers
    applied: dict = field(default_factory=dict)  # mode -> {'C.name': {'value', 'source'}}
    provenance: dict = None  # metrics.json's provenance: what was run, from where, on which host
    status: str = "running"  # 'complete', 'failed' or 'interrupted' once the run is over
    error: object = None  # the SimulationError of a mode that stopped early (its partial ``result``)
    signum: int = None  # the signal that interrupted the run


class Report:
    """What a session says while it runs; this one says nothing (the Python API, tests).  ``comanip run``'s
    console (``cli/run.py``) prints it.  Paths are the files' paths in the output folder."""

    def busy(self, text):
        """A step that takes seconds (loading the FMUs, drawing)."""

    def building(self, system):
        """comanip's FMUs of ``system`` may be about to be built (``make_plan``'s ``on_build``)."""

    def progress(self, mode):
        """A callable(k, n) the master calls every ~1 % of ``mode``'s steps, or None."""

    def note(self, text):
        """A note of the plan (a setting the run chose, e.g. the controller's h)."""

    def mode_done(self, mode, path, result, metrics, first):
        """``mode`` ran to its end; its CSV is ``path`` (None without a folder); ``first``: the first mode done."""

    def stopped(self, mode, message, partial, interrupted):
        """``mode`` failed or was interrupted; ``partial``: the path of what was simulated (None: nothing kept)."""

    def interrupted(self, signal_name, kept, folder):
        """A signal between the steps of the run; ``kept``: the names kept in ``folder`` (None: nothing begun)."""

    def figures(self, paths, skipped):
        """The figures written (paths) and those skipped ({name: why})."""

    def done(self, record):
        """The run is complete; ``record``: the path of its metrics.json (None without a folder)."""


class _NoStops:
    """The signals as they are (a library caller's); the master still stops between steps on Ctrl-C."""

    received = None

    def check(self):
        pass

    def note(self, signum):
        if self.received is None:
            self.received = signum

    def shielded(self):
        return contextlib.nullcontext()


def run_mode(system, options, *, shield=None, loaded=None, finished=None, failed=None):
    """One co-simulation of ``system`` with ``cosim.master.MasterOptions`` ``options``: the one loop of every run.

    The FMUs are loaded and freed inside ``shield()`` (a signal must not cut an FMU call short).  While they are
    loaded: ``loaded(sim)`` once set-up has succeeded, then ``finished(result)`` with the result, or
    ``failed(exc)`` with a SimulationError while stepping (its partial ``result``); returns the value of the one
    called (default: the result; without ``failed`` the error propagates).  A SimulationError at set-up
    propagates.
    """
    from ..cosim.master import CoSimulation

    shield = shield or contextlib.nullcontext
    with shield():
        sim = CoSimulation(system, options)
    try:
        if loaded is not None:
            loaded(sim)
        try:
            result = sim.run()
        except SimulationError as exc:
            if failed is None:
                raise
            return failed(exc)
        return finished(result) if finished is not None else result
    finally:
        with shield():
            sim.close()


def check_real_time_options(runtime, name):
    """The real-time settings (``real_time``, ``late_budget`` [s], ``cpu``, ``rt_priority``) need ``real_time``
    and must be sane; UserError otherwise.  ``name(key)``: how the caller spells a setting (``RunRequest.name``)."""
    late_budget, cpu, rt_priority = (runtime.get(k) for k in ("late_budget", "cpu", "rt_priority"))
    given = [name(k) for k, v in (("late_budget", late_budget), ("cpu", cpu), ("rt_priority", rt_priority))
             if v is not None]
    if given and not runtime.get("real_time"):
        raise UserError(f"{given[0]}: only with {name('real_time')}")
    if late_budget is not None and not (math.isfinite(late_budget) and late_budget > 0):
        raise UserError(f"{name('late_budget')} {late_budget!r}: must be a finite number of seconds > 0")
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(os.cpu_count() or 1))
    if cpu is not None and cpu not in cpus:
        raise UserError(f"{name('cpu')} {cpu}: not a CPU this process may use ({', '.join(map(str, cpus))})")
    if rt_priority is not None and not 1 <= rt_priority <= 99:
        raise UserError(f"{name('rt_priority')} {rt_priority}: must be an integer in [1, 99] (SCHED_FIFO)")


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


def _short(v):
    return f"{v:.6g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)


def output_names(plan, plots, output_file, option):
    """The names a run may write in its folder: metrics.json, each mode's CSV and partial CSV, the figures.

    UserError if ``output_file`` (named ``option``) names one of the others (its CSV would replace the run's
    metrics.json or a figure).
    """
    csvs = [n for m in plan.modes for n in (plan.csv_names[m], partial_name(plan.csv_names[m]))]
    others = [RECORD, *(FIGURES if plots else [])]
    if output_file is not None:
        clash = [n for n in csvs if n in (RECORD, *FIGURES)]
        if clash:
            raise UserError(f"{option} {output_file}: {clash[0]} is the name of the run's "
                            f"{'record' if clash[0] == RECORD else 'figure'}: give the CSV another name")
    return csvs + others


class Session:
    """One run of a request: its modes in turn, then the figures; metrics.json after every change of state.

    ``request``: a ``scenario.RunRequest`` (its ``names`` spell the settings as the caller does);
    ``ssp``, ``hil``, ``native``: the system (``scenario.open_system``); ``out``: the output folder (None:
    none, unless ``request.output_file`` names a CSV, whose folder it is); ``plots``: draw the figures (with
    a folder); ``runtime``: the master's real-time settings (``check_real_time_options``) and any other
    ``MasterOptions`` field; ``command``: the command line for the provenance; ``report``: a ``Report``;
    ``signals``: handle Ctrl-C and SIGTERM (``stops.StopRequests``, the main thread of a command).
    """

    def __init__(self, request, *, ssp=None, hil=False, native=False, out=None, plots=True, runtime=None,
                 command=None, report=None, signals=False):
        self.request, self.ssp, self.hil, self.native = request, ssp, hil, native
        self.out_path, self.plots, self.runtime = out, plots, dict(runtime or {})
        self.command, self.report, self.signals = command, report or Report(), signals
        self.plan = self.out = self.show = self.outcome = None
        self.stops = _NoStops()
        self.results, self.metrics, self.applied, self.modes = {}, {}, {}, {}  # modes: metrics.json's per mode

    # ------------------------------------------------------------------ set-up
    def folder(self):
        """The ``OutputFolder`` of the request (None: the run writes no files); UserError for a bad one."""
        request, name = self.request, self.request.name
        if request.output_file is not None:
            out_dir = Path(request.output_file).parent
            if self.out_path is not None and Path(os.path.abspath(self.out_path)) != Path(os.path.abspath(out_dir)):
                raise UserError(f"{name('output_file')} {request.output_file} and {name('out')} {self.out_path}: "
                                "the CSV and metrics.json go into one folder; give one of them")
            return OutputFolder(out_dir, name("output_file"), request.output_file)
        return OutputFolder(self.out_path, name("out")) if self.out_path is not None else None

    def run(self):
        """Run the request; the ``Outcome`` (status 'complete', 'failed' or 'interrupted').  UserError before
        anything is written for a request, system or folder that is wrong; Interrupted for a signal before
        the run began (nothing written)."""
        from ..scenario import make_plan, open_system
        from ..scenario.plan import check_request

        check_request(self.request)
        check_real_time_options(self.runtime, self.request.name)
        self.out = self.folder()
        if self.out is not None:
            self.out.check()
        name = self.request.name
        with contextlib.ExitStack() as stack:
            if self.signals:
                self.stops = stack.enter_context(StopRequests())
            opened = stack.enter_context(open_system(self.ssp, hil=self.hil, native=self.native, option=name("ssp"),
                                                     native_option=name("native")))
            self.show = opened.show
            try:
                self.plan = make_plan(self.request, opened, on_build=self.report.building)
            except UserError as exc:
                raise UserError(self.show(str(exc))) from None
            self.stops.check()
            if self.out is not None:
                self.out.claim(output_names(self.plan, self.plots, self.request.output_file, name("output_file")),
                               self.input_files())
            for note in self.plan.notes:
                self.report.note(note)
            if self.out is None:
                return self.execute(opened.shown)
            self.out.create()
            try:
                return self.execute(opened.shown)
            finally:
                self.out.abandon()  # a run that wrote nothing (refused at set-up, a full disk) leaves no empty folder

    def input_files(self):
        """(how the run names it, path) of every file the run reads: the system, its parameter sets, --ssv, the FMUs."""
        plan, show, name = self.plan, self.show, self.request.name
        system = plan.system
        base = Path(system.base_dir or ".")
        files = [(f"{name('ssp')} {self.ssp}", self.ssp)] if self.ssp is not None else []
        if system.ssd_path is not None:
            files.append((f"the system {show(str(system.ssd_path))}", system.ssd_path))
        files += [(f"its parameter set {show(str(base / s))}", base / s) for s in system.parameter_sources]
        files += [(f"{name('ssv')} {p}", p) for p in plan.ssv_files]
        files += [(f"the FMU {f.shown}", f.path) for f in plan.fmus.values()]
        return files

    def new_provenance(self, ssd_shown):
        """metrics.json's provenance of this run before it starts: what was run, from where, on which host."""
        plan, show, ssp = self.plan, self.show, self.ssp
        system = plan.system
        base = Path(system.base_dir or ".")
        archive = ssp if ssp is not None and Path(ssp).suffix.lower() == ".ssp" else None
        return {
            "run_id": pv.new_run_id(),
            "status": "running",
            "started": pv.now(),
            "ended": None,
            "comanip": {"version": pv.comanip_version(), "git": pv.git_commit()},
            "command": None if self.command is None else list(self.command),
            "cwd": os.getcwd(),
            "system": {"file": ssd_shown, "name": system.name, "archive": str(archive) if archive else None,
                       "sha256": pv.sha256(archive if archive else system.ssd_path),
                       "parameter_sets": [{"file": show(str(base / s)), "sha256": pv.sha256(base / s)}
                                          for s in system.parameter_sources]},
            "ssv": [{"file": str(p), "sha256": pv.sha256(p)} for p in plan.ssv_files],
            "experiment": {"start_time_s": plan.start, "stop_time_s": plan.stop, "step_size_s": plan.step,
                           "steps": plan.n_steps, "scheme": plan.scheme, "output_every_steps": plan.every,
                           "output_interval_s": plan.every * plan.step,
                           "real_time": bool(self.runtime.get("real_time"))},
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
        """metrics.json with ``status`` (running, complete, failed, interrupted); only with a folder."""
        from ..cosim.metrics import json_text

        self.provenance["status"] = status
        if status != "running":
            self.provenance["ended"] = pv.now()
        if self.out is None:
            return
        self.provenance["files"] = self.out.file_records()  # name, size, SHA-256: what a later run may remove
        doc = {**self.modes, "provenance": self.provenance}
        with self.stops.shielded():
            self.out.write(RECORD, json_text(doc))

    def write(self, name, data):
        """Write ``data`` as ``name`` in the folder (a signal meanwhile is only noted); its path, None without one."""
        if self.out is None:
            return None
        with self.stops.shielded():
            return self.out.write(name, data)

    def context(self):
        """What was run, for the figures' captions: scheme, modes, every parameter the user or the system set off
        its FMU's default.  The host delay the master applies belongs to the scheme, not to the parameters; the
        repository's system with no parameter changed is the paper scenario."""
        from ..fmu_build import _repository_system
        from ..scenario.plan import HOST_DELAY_SOURCE

        changed, delays = {}, {}
        for mode in self.plan.modes:
            applied = self.applied.get(mode, {})
            for key, value in non_default_values(self.plan, applied).items():
                if applied[key]["source"] == HOST_DELAY_SOURCE:
                    delays[key] = value
                elif key != self.plan.mode_key:
                    changed[key] = value
        scheme = f"{self.plan.scheme} scheme"
        if delays:
            scheme += f" (the master's host delay {', '.join(f'{k} = {_short(v)}' for k, v in sorted(delays.items()))})"
        parts = [scheme, "modes " + ", ".join(self.plan.modes),
                 f"h = {self.plan.step:g} s, {self.plan.stop - self.plan.start:g} s"]
        if changed:
            parts.append("parameters off the FMUs' defaults: " + ", ".join(f"{k} = {_short(v)}" for k, v in
                                                                         sorted(changed.items())))
        elif _repository_system(self.plan.system.base_dir):
            parts.insert(0, "the paper scenario (no parameter changed)")
        else:
            parts.append("parameters off the FMUs' defaults: none")
        return "; ".join(parts)

    def cycle_settings(self, mode):
        """(T, T0, Phi, F_max) applied in ``mode``: the controller's cycle [s], Phi, the human's saturation [N]."""
        from ..scenario.run import cycle_settings

        return cycle_settings(self.values(mode))

    def values(self, mode):
        """{'C.name': value} applied in ``mode``."""
        return {k: a["value"] for k, a in self.applied.get(mode, {}).items()}

    # ------------------------------------------------------------------ running
    def execute(self, ssd_shown):
        """The modes in turn, the figures, the final record; the Outcome.  ``ssd_shown``: the system as named."""
        self.provenance = self.new_provenance(ssd_shown)
        self.outcome = Outcome(self.plan, self.results, self.metrics, self.applied, provenance=self.provenance)
        try:
            for mode in self.plan.modes:
                if not self.run_mode(mode):
                    return self.outcome
            self.figures()
            self.stops.check()
            self.write_metrics("complete")
        except Interrupted as exc:
            return self.interrupted(exc.signum)
        self.outcome.status = "complete"
        self.report.done(self.out.path / RECORD if self.out is not None else None)
        return self.outcome

    def run_mode(self, mode):
        """Run ``mode``: True if it ran to its end, False if it stopped early (``stopped_early``)."""
        from ..scenario.run import master_options, run_metrics

        plan = self.plan
        options = master_options(plan, mode, progress=self.report.progress(mode), **self.runtime)
        self.report.busy(f"{mode}: loading the FMUs ...")

        from ..cosim.machine_load import MachineLoad, late_note

        machine = []  # the load before and during a paced run (MachineLoad), once set-up has succeeded

        def loaded(sim):
            self.stops.check()
            if self.out is not None:
                self.out.begin()
            self.applied[mode] = plan.applied(mode, getattr(sim, "applied_delays", {}))
            self.provenance.setdefault("loop", {})[mode] = sim.loop_record()  # the step loop that runs, and why
            self.write_metrics("running")
            if self.runtime.get("real_time"):
                machine.append(MachineLoad())

        def finished(result):
            result.info["real_time"] = bool(self.runtime.get("real_time"))
            path = self.write(plan.csv_names[mode], result.csv_chunks())  # on disk before the FMUs are freed
            self.results[mode] = result
            with self.stops.shielded():  # a signal now must not lose the numbers of a finished simulation
                m = run_metrics(result, self.values(mode), every_step=plan.every == 1)
                if machine:
                    m["machine_load"] = machine[0].finish()
                    note = late_note(m, plan.step, m["machine_load"])
                    if note is not None:
                        m["real_time_notes"] = [*m.get("real_time_notes", []), note]
                self.metrics[mode] = m
                self.modes[mode] = {"status": "complete", "file": plan.csv_names[mode] if self.out else None, **m}
                self.write_metrics("running")
            return path, result, m

        try:
            done = run_mode(plan.system, options, shield=self.stops.shielded, loaded=loaded, finished=finished,
                            failed=lambda exc: self.stopped_early(mode, exc))
        except SimulationError as exc:
            self.stops.check()  # a signal during set-up surfaces as a failed FMU call
            if self.out is not None and self.out.begun:  # a later mode: this run's files so far stay, marked failed
                self.write_metrics("failed")
            raise UserError(self.setup_failure(mode, exc)) from None
        if done is False:
            return False
        path, result, m = done
        self.stops.check()
        self.report.mode_done(mode, path, result, m, first=len(self.results) == 1)
        return True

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
        """A mode that failed or was interrupted: what was simulated as <mode>.partial.csv, said in metrics.json."""
        result = exc.result
        info = result.info if result is not None else {}
        signal_name = info.get("signal")
        if signal_name:
            self.stops.note(int(getattr(signal, signal_name)))
        name = partial_name(self.plan.csv_names[mode])
        message = self.show(str(exc))
        path = None
        if result is not None:
            result = result.without_repeated_last_row()
            path = self.write(name, result.csv_chunks())
        self.modes[mode] = {"status": "partial", "file": name if path is not None else None, "error": message,
                            "steps": int(info.get("steps", 0)),
                            "t_end_s": float(result.time[-1]) if result is not None and len(result) else None,
                            "wall_time_s": info.get("wall_time_s")}
        interrupted = bool(info.get("interrupted"))
        self.write_metrics("interrupted" if interrupted else "failed")
        self.outcome.status, self.outcome.error = ("interrupted" if interrupted else "failed"), exc
        if interrupted:
            self.outcome.signum = self.stops.received or signal.SIGINT
        self.report.stopped(mode, message, path, interrupted)
        return False

    def interrupted(self, signum):
        """A signal between the steps of the run (loading, writing, drawing)."""
        kept = None
        if self.out is not None and self.out.begun:
            try:
                self.write_metrics("interrupted")
            except (UserError, Interrupted):
                pass
            kept = [n for n in self.out.written if n != RECORD]
        self.outcome.status, self.outcome.signum = "interrupted", signum
        self.report.interrupted(StopRequests.name(signum), kept, self.out.path if self.out is not None else None)
        return self.outcome

    def figures(self):
        """The figures of the modes that ran (with a folder, unless ``plots`` is False); skipped ones in the record."""
        if not self.plots or self.out is None or not self.results:
            return
        from .plots import plot_all

        self.report.busy("drawing the figures ...")
        T, T0, Phi, F_max = self.cycle_settings(next(iter(self.results)))

        def save(name, data):
            self.write(name, data)
            self.stops.check()

        # A signal must not cut matplotlib's code short (pyparsing's half-built objects then fail in their
        # __del__ with a traceback): it is noted while a figure is drawn and acted on once it is saved (save).
        with self.stops.shielded():
            written, skipped = plot_all(self.results, save, T, T0, Phi, F_max, every_step=self.plan.every == 1,
                                        context=self.context())
        self.report.figures([self.out.path / name for name in written], skipped)
        self.provenance["figures_skipped"] = skipped
