"""Run a sweep: the points of a spec, each a co-simulation on a Dask worker, into one table.

``prepare(spec, options)`` reads the system (the spec's, ``--ssp`` or the
repository's SSD), resolves every point's parameters (the system's, the SSV
files', ``[fixed]``, the axes') and checks them against the FMUs' model
descriptions (names, Integer types, declared min/max), so that a bad spec ends
before any worker starts.  ``run_sweep`` then computes what the table lacks.

Execution (``execute``): a ``distributed.LocalCluster`` of worker processes
(one per core, one thread each; pythonfmu FMUs in a process share one
interpreter) started and stopped here, or the cluster of ``--scheduler``.  Each
point is one Dask task; the scheduling is Dask's own (``cluster``): task
retries for a failed point, ``allowed-failures`` for the points of a lost
worker, a worker plugin that has the nanny restart a worker after
``recycle_after`` points.  A point's own failure comes back as a row
(``worker.run_point``).  Every finished point is in the journal before the
next is handled (``table``), so nothing finished is lost.
"""

import collections
import os
import shutil
import signal
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from comanip.plant.errors import Error

from .classes import CLASSES, FAILED, RULE, point_class
from .spec import MODES, SpecError
from .table import (
    Journal,
    TableError,
    csv_of_table,
    flatten_row,
    lock_for,
    paths_for,
    read_journal,
    read_table,
    write_table,
)

__all__ = ["SweepOptions", "Plan", "prepare", "run_sweep", "execute", "SweepError", "DEFAULT_RECYCLE_AFTER",
           "WORKERS_PER_CORE", "usable_cores", "max_workers", "check_workers"]

DEFAULT_RECYCLE_AFTER = 50  # points per worker process before its nanny restarts it
# A local cluster has at most this many worker processes per core this process may use: more only compete for
# the cores (each point is one thread of CPU work), and their start and their stop take seconds each
# (--workers 1000 on 2 cores: ~100 s to stop, 126 tracebacks; issue 31, item 8).
WORKERS_PER_CORE = 2


class SweepError(Error, RuntimeError):
    """A sweep that cannot start or go on (no workers, a lost scheduler); the message says what to do."""


@dataclass
class SweepOptions:
    table: Path
    csv: bool = False
    resume: bool = False
    overwrite: bool = False
    workers: int = None  # LocalCluster worker processes (default: one per core)
    scheduler: str = None  # tcp://HOST:PORT of an existing cluster
    in_process: bool = False  # the in-process closed loop instead of the FMUs
    native: bool = False  # the native C twins of comanip's FMUs (docs/native-twins.md)
    loop: str = None  # the master's step loop, python | compiled (None: the spec's, else compiled where all native)
    recycle_after: int = DEFAULT_RECYCLE_AFTER  # 0: never
    progress: bool = None  # None: on a terminal only
    ssp: Path = None  # overrides the spec's system
    ssv: list = field(default_factory=list)  # applied after the spec's
    stream: object = None  # messages (default stderr)


@dataclass
class Plan:
    spec: object
    tasks: list  # one dict per point (worker.run_point's argument)
    inputs: list  # one {column: value} per point
    input_columns: list
    fingerprint: str
    meta: dict
    digest: str = None
    payload: bytes = None


def _parameters(fmus):
    """{'Component.name': fmpy ScalarVariable} of every parameter of the system's FMUs."""
    return {f"{comp}.{v.name}": v for comp, fmu in fmus.items() for v in fmu.md.modelVariables
            if v.causality == "parameter"}


def _units(spec, columns, variables):
    """{input column: its unit} for the figures: a parameter's unit; a scale factor '1'; mode, scheme none."""
    axes = {a.name: a for a in spec.axes}
    out = {}
    for c in columns:
        a = axes.get(c)
        if c in variables:
            out[c] = getattr(variables[c], "unit", None)
        elif a is not None and a.scale and not a.set:
            out[c] = "1"
        elif a is not None and a.set and a.set[0] in variables:
            out[c] = getattr(variables[a.set[0]], "unit", None)
    return out


def prepare(spec, options):
    """The Plan of a spec: every point's task and inputs; a UserError (SpecError) for anything wrong in it.

    The system, the precedence of values and every check of a value are the library's
    (``scenario``), as for ``comanip run``: the system's values, the spec's SSV files, ``--ssv``,
    ``[fixed]``, then each point's axes; each checked against its FMU before any worker starts.
    """
    from ..scenario.plan import (
        check_connections,
        check_cycle_steps,
        check_table,
        experiment,
        resolve_settings,
        result_columns,
        ssv_settings,
        system_settings,
    )
    from ..scenario.system import describe_fmus, open_system
    from ..scenario.values import Setting, check_value, start_value
    from .worker import system_payload

    system_path = options.ssp or spec.system
    option = "--ssp" if options.ssp else f"{spec.path}: system"
    if options.native and options.in_process:
        raise SpecError("--native and --in-process: the in-process loop runs no FMUs; give one of them")
    with open_system(system_path, option=option, native=options.native) as opened:
        system, shown = opened.system, opened.shown
        system_path = system_path or shown
        if options.in_process and set(system.components) != {"Plant", "Human", "Controller"}:
            raise SpecError(f"{system_path}: --in-process runs comanip's own Plant, Human and Controller only "
                            f"(this system has {', '.join(system.components)})")
        fmus = describe_fmus(system, opened.show)
        check_connections(system, fmus, shown)
        variables = _parameters(fmus)
        integers = {k for k, v in variables.items() if v.type == "Integer"}
        spec.check_against(variables, integers)
        _, stop, step, n_steps = experiment(system, shown, spec.stop_time, spec.step,
                                            stop_option=f"{spec.path}: stop_time", step_option=f"{spec.path}: step")
        check_table(n_steps, 1, result_columns(fmus), f"{spec.path}: stop_time = {stop:g}" if spec.stop_time
                    is not None else f"{shown}: stopTime {stop:g}", every_option=None)  # a point's table, on its worker
        layers = [ssv_settings(system, ssv, f"{spec.path}: ssv") for ssv in spec.ssv]
        layers += [ssv_settings(system, ssv) for ssv in options.ssv]
        layers.append({k: Setting(v, f"{spec.path}: [fixed]", True) for k, v in spec.fixed.items()})
        settings, _ = resolve_settings(system, fmus, shown, layers, step, spec.step is not None,
                                       system_settings(system, shown, opened.show), f"{spec.path}: step")
        # a scaled axis scales the value the point would otherwise have: the settings', else the FMU's start value
        scale_from = {k: start_value(v) for k, v in variables.items() if start_value(v) is not None}
        scale_from.update((k, s.value) for k, s in settings.items())
        connected = {(c.end_element, c.end_connector) for c in system.connections}
        # the full-cycle spectral radius per point, where the system is comanip's own loop
        floquet = {c: f.md.coSimulation.modelIdentifier for c, f in fmus.items()} == {
            "Plant": "ComanipPlant", "Human": "ComanipHuman", "Controller": "ComanipController"}
        derived = [t for a in spec.axes for t in a.targets if t != a.name]
        input_columns = [a.name for a in spec.axes] + [t for t in derived if t not in {a.name for a in spec.axes}]
        tasks, inputs = [], []
        base = {k: s.value for k, s in settings.items()}
        axis_of = {t: a for a in spec.axes for t in a.targets}
        for i, point in enumerate(spec.points()):
            run_settings, assigned = spec.assignments(point, scale_from)
            params = dict(base)
            for key, value in assigned.items():
                a = axis_of[key]
                how = f" ({a.name} = {point[a.name]!r}" + (f" x the base {scale_from[key]!r} of {key})"
                                                           if key in a.scale else ")") if a.name != key else ""
                setting = Setting(value, f"{spec.path}: axis point {i}{how}", True)
                assigned[key] = params[key] = check_value(key, setting, fmus[key.partition(".")[0]], connected)
            check_cycle_steps({**settings, **{k: Setting(v, f"{spec.path}: axis point {i}", True)
                                              for k, v in assigned.items()}}, fmus, step)
            if "Controller" in system.components and "Controller.mode" not in spec.fixed:
                params["Controller.mode"] = MODES[run_settings["mode"]]
            tasks.append({"point": i, "params": params, "scheme": run_settings["scheme"], "stop_time": stop,
                          "step": step, "in_process": options.in_process, "floquet": floquet,
                          "loop": options.loop or spec.loop})
            inputs.append({**point, **{t: assigned[t] for t in derived}})
        units = _units(spec, input_columns, variables)
        extra = {"in_process": options.in_process, "system": str(system_path), "ssv": [str(s) for s in options.ssv]}
        if options.native:  # (a table of the pythonfmu FMUs keeps the fingerprint it had)
            extra["native"] = True
        fingerprint = spec.fingerprint(extra=extra)
        digest, payload = system_payload(system, with_fmus=not options.in_process)
    for t in tasks:
        t["digest"] = digest
    meta = {"fingerprint": fingerprint, "spec_path": str(spec.path), "spec": spec.text, "system": str(system_path),
            "points": len(tasks), "axes": [a.name for a in spec.axes], "inputs": input_columns, "units": units,
            "settings": {"mode": spec.mode, "scheme": spec.scheme, "stop_time": stop, "step": step,
                         "in_process": options.in_process, "native": options.native,
                         "loop": options.loop or spec.loop},
            "fixed": spec.fixed, "base": {k: v for k, v in base.items() if isinstance(v, (int, float, str))},
            "classes": {"names": list(CLASSES), "rule": RULE}}
    return Plan(spec, tasks, inputs, input_columns, fingerprint, meta, digest, payload)


# --------------------------------------------------------------------------------------------- resume


def _check_targets(options):
    """Refuse, before anything is computed, a table, journal or CSV path comanip would not replace (a link, a
    folder, a FIFO, a device, a file that is not comanip's: ``files.check_target``), even with --overwrite.
    Returns True if the CSV there is the existing table's own (which this sweep may replace or remove)."""
    from .. import files

    table, journal, csv = paths_for(options.table)
    files.check_target(table, replace=True)  # its kind: what is in it is read below (--overwrite) or by _existing
    files.check_target(journal, replace=True)
    if options.overwrite:  # starts again, but never over a file that is not a comanip table or journal
        for path, read in ((table, read_table), (journal, read_journal)):
            if files.lstat_or_none(path) is not None:
                try:
                    read(path)
                except TableError as exc:
                    raise files.WriteRefused(f"{exc}: comanip does not replace it, even with --overwrite; move it "
                                             "or give another --out") from None
    own_csv = csv_of_table(table, csv)
    if options.csv:
        files.check_target(csv, provable=lambda p: own_csv, why="the CSV of the comanip table beside it")
    return own_csv


def _existing(plan, options):
    """{point: row} already computed (table and journal), after checking they belong to this sweep.

    --overwrite starts again without removing anything yet: the new journal replaces the old one, the new
    table the old one once every point has a row (so a sweep that fails keeps the previous table)."""
    table, journal, csv = paths_for(options.table)
    if options.overwrite:
        return {}
    found = [p for p in (table, journal) if files_lstat(p) is not None]
    if found and not options.resume:
        raise SpecError(f"{found[0]}: exists (a sweep's {'table' if found[0] == table else 'journal'}): "
                        f"--resume computes what it lacks, --overwrite starts again")
    rows = {}
    try:
        if files_lstat(table) is not None:
            meta, old = read_table(table)
            _same_sweep(meta, plan, table)
            rows.update((r["point"], r) for r in old)
        if files_lstat(journal) is not None:
            header, old = read_journal(journal)
            _same_sweep(header, plan, journal)
            rows.update((r["point"], r) for r in old)
    except TableError as exc:
        raise SpecError(str(exc)) from None
    return {k: r for k, r in rows.items() if 0 <= k < len(plan.tasks)}


def files_lstat(path):
    from ..files import lstat_or_none

    return lstat_or_none(path)


def _same_sweep(meta, plan, path):
    if meta.get("fingerprint") != plan.fingerprint:
        raise SpecError(f"{path}: made by another sweep (fingerprint {meta.get('fingerprint')}, this spec's "
                        f"{plan.fingerprint}): give another --out, or --overwrite")


def run_sweep(spec, options):
    """Compute the spec's missing points and write the table; returns a summary dict.

    Raises SpecError (a user's error), SweepError, or KeyboardInterrupt (Ctrl-C, SIGTERM) with the
    journal in place for ``--resume``.
    """
    stream = options.stream or sys.stderr
    plan = prepare(spec, options)
    table, journal_path, csv = paths_for(options.table)
    from ..files import lstat_or_none, make_folder, remove_folders

    made = make_folder(table.parent, f"--out {table}")
    try:
        with lock_for(table):  # a second sweep into this table meanwhile exits 2 naming this one's PID
            return _run_locked(plan, options, stream, table, journal_path, csv)
    finally:
        try:
            nothing = lstat_or_none(journal_path) is None and lstat_or_none(table) is None
        except OSError:  # a name too long: nothing could be written
            nothing = True
        if nothing:
            remove_folders(made)  # nothing written: the folders made for it go again


def _run_locked(plan, options, stream, table, journal_path, csv):
    from ..files import remove_if_regular

    own_csv = _check_targets(options)
    rows = _existing(plan, options)
    todo = [t for t in plan.tasks if rows.get(t["point"], {}).get("status") not in ("ok", "diverged")]
    summary = {"points": len(plan.tasks), "computed": 0, "todo": len(todo), "table": table, "csv": None}
    header = {k: plan.meta[k] for k in ("fingerprint", "spec_path", "system", "points", "axes", "inputs", "units",
                                        "settings")}
    if todo:
        new = options.overwrite or files_lstat(journal_path) is None
        journal = Journal(journal_path, header, new=new, replace=options.overwrite)
        done_before = len(plan.tasks) - len(todo)
        print(f"sweep: {len(plan.tasks)} points, {len(todo)} to compute"
              + (f" ({done_before} already in the table)" if done_before else "")
              + f"; journal {journal_path}", file=stream)

        def on_row(row):
            flat = flatten_row(row, plan.inputs[row["point"]])
            journal.append(flat)
            rows[row["point"]] = flat
            summary["computed"] += 1

        try:
            summary.update(execute(plan, todo, options, on_row, stream))
        except BaseException:
            journal.close()
            if new and not summary["computed"]:  # a journal of no point (no cluster, stopped at once) goes again,
                remove_if_regular(journal_path)  # so that the next try needs no --resume (issue 31, item 11)
            raise
        journal.close()
    start_cols = ["point"] + plan.input_columns
    write_table(table, list(rows.values()), plan.meta, first=start_cols, csv=csv if options.csv else None,
                replace_csv=own_csv)
    if own_csv and not options.csv:  # the old table's CSV no longer shows the table: it goes (only if unchanged)
        remove_if_regular(csv)
    remove_if_regular(journal_path)
    summary["csv"] = csv if options.csv else None
    counts = collections.Counter(r.get("class") or point_class(r["status"], None) for r in rows.values())
    summary["classes"] = {c: counts[c] for c in CLASSES}
    summary["failed"] = counts[FAILED]
    return summary


# ------------------------------------------------------------------------------------------ execution


def _progress(total, options, stream):
    enabled = options.progress if options.progress is not None else stream.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="pt", file=stream, dynamic_ncols=True, smoothing=0.1)


def _on_sigterm(signum, frame):
    from ..errors import Interrupted

    raise Interrupted(signum)  # like Ctrl-C; the command exits 128 + 15


def usable_cores():
    """The cores this process may run on (its CPU affinity; the machine's count where there is none)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def max_workers():
    """The most worker processes a local cluster may have: ``WORKERS_PER_CORE`` per usable core."""
    return WORKERS_PER_CORE * usable_cores()


def check_workers(workers, option="workers"):
    """``workers`` (None: one per core) checked against ``max_workers``; a UserError naming ``option``."""
    from ..errors import UserError

    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UserError(f"{option} {workers!r}: must be an integer >= 1")
    if workers > max_workers():
        raise UserError(f"{option} {workers}: at most {max_workers()} worker processes ({WORKERS_PER_CORE} per core "
                        f"of the {usable_cores()} this process may use)")
    return workers


def _client(options, scratch, points):
    """(client, cluster) of --scheduler (cluster None) or of a LocalCluster of ``--workers`` processes (default
    one per usable core, never more than ``points``) writing into ``scratch`` (``cluster.start_client``)."""
    from .cluster import start_client

    n = max(1, min(check_workers(options.workers, "--workers") or usable_cores(), points))
    try:
        return start_client(options.scheduler, n, scratch)
    except (OSError, TimeoutError) as exc:
        if not options.scheduler:
            raise
        raise SweepError(f"--scheduler {options.scheduler}: cannot connect ({exc})") from None


def _lost_row(task, exc):
    """The row of a point Dask gave up on: its workers died (KilledWorker) or none was left (NoWorkerError)."""
    from distributed.scheduler import KilledWorker, NoWorkerError

    from .cluster import MAX_LOST, WORKER_WAIT_S

    if isinstance(exc, NoWorkerError):
        raise SweepError(f"every worker is gone and none came back within {WORKER_WAIT_S:.0f} s") from None
    if isinstance(exc, KilledWorker):
        message = (f"its worker process was lost {MAX_LOST} times while it ran or waited "
                   "(does this point kill the process?)")
    else:
        message = f"{type(exc).__name__}: {exc}"
    return {"point": task["point"], "status": "failed", "message": message}


def execute(plan, todo, options, on_row, stream=None, hooks=None):
    """Compute ``todo`` (tasks of ``plan``) on Dask; ``on_row(row)`` for each point's final row, as it comes.

    Every point is one Dask task, submitted at once in point order; Dask schedules, retries a failed point
    (``RETRIES``), re-runs the points of a lost worker (``allowed-failures``) and, with ``recycle_after``,
    restarts workers (``RecyclePlugin``): see ``cluster``.  ``hooks`` (for the benchmark): {'on_start':
    f(client) when the workers are ready and before the points go out, 'before_close': f(client) after the
    last point}.

    Returns {'workers': distinct worker processes used, 'restarts', 'retries', 'wall_s'}.
    """
    from distributed import as_completed

    from .cluster import RETRIES, WORKER_WAIT_S, PointFailed, RecyclePlugin, run_point_or_raise
    from .worker import SystemPlugin

    stream = stream or sys.stderr
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread
        previous = None
    client = cluster = bar = None
    futures, plugins = {}, []
    start = time.perf_counter()
    pids = set()
    sweep = f"{plan.fingerprint[:12]}-{uuid.uuid4().hex[:12]}"  # ends every key of this run (a cluster outlives it)
    # a local cluster's workers write only into this folder, removed when the cluster is closed (also at Ctrl-C,
    # SIGTERM: a worker killed by its nanny runs no clean-up of its own)
    scratch = None if options.scheduler else tempfile.mkdtemp(prefix="comanip_sweep_cluster_")
    try:
        client, cluster = _client(options, scratch, len(todo))
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            raise SweepError(f"no worker joined {options.scheduler or 'the local cluster'} within "
                             f"{WORKER_WAIT_S:.0f} s") from None
        plugins.append(SystemPlugin(plan.digest, plan.payload))
        if options.recycle_after and options.recycle_after > 0:
            plugins.append(RecyclePlugin(sweep, options.recycle_after))
        for plugin in plugins:
            client.register_plugin(plugin, name=plugin.name)
        where = options.scheduler or f"a local cluster of {len(client.nthreads())} worker processes"
        print(f"sweep: running on {where}", file=stream)
        bar = _progress(len(todo), options, stream)
        hooks = hooks or {}
        if "on_start" in hooks:
            hooks["on_start"](client)
        counts, retried = collections.Counter(), 0
        for task in todo:
            fut = client.submit(run_point_or_raise, task, sweep, key=f"comanip-point-{task['point']}-{sweep}",
                                retries=RETRIES, pure=False)
            futures[fut.key] = (fut, task)
        for fut in as_completed([f for f, _ in futures.values()]):
            _, task = futures.pop(fut.key)
            if fut.status == "finished":
                row = fut.result()
            else:
                exc = fut.exception()
                row = exc.row if isinstance(exc, PointFailed) else _lost_row(task, exc)
            fut.release()  # its result leaves the worker (which a recycled worker waits for)
            failed = _failed_attempts(client, sweep, task["point"])  # Dask's retries of this point are these
            retried += failed - (row["status"] == "failed" and failed > RETRIES)  # the last one was not retried
            row["attempts"] = 1 + min(failed, RETRIES)
            if row.get("worker_pid"):
                pids.add((row.get("worker"), row["worker_pid"]))
            on_row(row)
            counts[row.get("class") or row["status"]] += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix({c: counts[c] for c in CLASSES if counts[c]}, refresh=False)
        if "before_close" in hooks:
            hooks["before_close"](client)
        events = _events(client, sweep)
        if any(e["what"] == "no-nanny" for e in events):
            print("sweep: workers are not recycled (a worker without a nanny would not come back); start them "
                  "with a nanny", file=stream)
        return {"workers": len(pids), "restarts": sum(e["what"] == "recycled" for e in events), "retries": retried,
                "wall_s": time.perf_counter() - start}
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            _close_client(client, [f for f, _ in futures.values()], plugins if options.scheduler else [])
        if cluster is not None:
            try:
                cluster.close(timeout=30)
            except Exception:
                pass
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _events(client, sweep):
    """The events this sweep's workers logged (``cluster.EVENT_TOPIC``): failed attempts, recycled workers."""
    from .cluster import EVENT_TOPIC

    return [e for _, e in client.get_events(EVENT_TOPIC) if isinstance(e, dict) and e.get("sweep") == sweep]


def _failed_attempts(client, sweep, point):
    """How often ``point`` came back failed (each a Dask retry but the last); its worker logged each before its
    task erred, so the scheduler has them all once the point's final state reaches the client."""
    return sum(e["what"] == "failed" and e.get("point") == point for e in _events(client, sweep))


def _close_client(client, pending, plugins):
    """Cancel what is still pending, remove this sweep's plugins from a cluster that outlives it, close."""
    try:
        if pending:
            client.cancel(pending, force=True)
        for plugin in plugins:
            client.unregister_worker_plugin(plugin.name)
    except Exception:
        pass
    try:
        client.close(timeout=30)
    except Exception:
        pass
