"""Run a sweep: the points of a spec, each a co-simulation on a Dask worker, into one table.

``prepare(spec, options)`` reads the system (the spec's, ``--ssp`` or the
repository's SSD), resolves every point's parameters (the system's, the SSV
files', ``[fixed]``, the axes') and checks them against the FMUs' model
descriptions (names, Integer types, declared min/max), so that a bad spec ends
before any worker starts.  ``run_sweep`` then computes what the table lacks.

Execution (``execute``): a ``distributed.LocalCluster`` of worker processes
(one per core, one thread each; pythonfmu FMUs in a process share one
interpreter) started and stopped here, or the cluster of ``--scheduler``.  The
client feeds each worker at most (threads + 1) points at a time, so a worker
that has run ``recycle_after`` points is idle, with its results collected,
when it is restarted by its nanny.  A point's own failure comes back as a row
(``worker.run_point``); a lost worker's points are re-run by Dask elsewhere;
a failed point is retried once.  Every finished point is in the journal
before the next is handled (``table``), so nothing finished is lost.
"""

import collections
import logging
import os
import shutil
import signal
import sys
import tempfile
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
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
WORKER_WAIT_S = 120.0  # how long to wait for the first worker of a cluster
MAX_LOST = 3  # a point whose worker vanished this often while it was in flight is recorded as failed
# The local cluster's workers wake their event loop less often.  Each wake-up takes the GIL from the point
# being co-simulated in the worker's other thread: Dask's statistical profiler samples that thread's stack
# every 10 ms, the loop's tick monitor runs every 20 ms, the memory monitor every 100 ms, the system monitor
# every 500 ms.  Without the profiler and with the others at 1-5 s, a point on one worker costs ~7 % less
# CPU (docs/sweep.md, "Execution").
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}
LOG_ENV = "COMANIP_SWEEP_LOG"  # the local cluster's log level (default CRITICAL: quiet), e.g. INFO to see it work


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


def _client(options, stream, scratch=None, points=None):
    """(client, cluster): of --scheduler (cluster None), or of a LocalCluster whose workers keep every file they
    make in ``scratch`` (Dask's scratch space, and TMPDIR: the FMUs they extract, the system's folder)."""
    from distributed import Client, LocalCluster

    if options.scheduler:
        try:
            client = Client(options.scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"--scheduler {options.scheduler}: cannot connect ({exc})") from None
        return client, None
    import dask

    n = check_workers(options.workers, "--workers") or usable_cores()
    if points is not None:  # no more processes than points to compute: the others would only start and stop
        n = max(1, min(n, points))
    level = os.environ.get(LOG_ENV, "CRITICAL").upper()
    where, config = {}, dict(WORKER_CONFIG)  # the nannies hand the configuration to the worker processes
    if scratch is not None:
        tmp = os.path.join(scratch, "tmp")
        os.makedirs(tmp, exist_ok=True)
        where = {"local_directory": scratch, "env": {"TMPDIR": tmp}}  # the nannies and workers
        config["temporary-directory"] = scratch  # the scheduler's own dask-scratch-space
    from distributed.deploy.spec import SpecCluster

    before = set(SpecCluster._instances)
    try:
        with warnings.catch_warnings(), dask.config.set(config):
            warnings.filterwarnings("ignore", message="Port .* is already in use")  # the HTTP endpoint moves off 8787
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=getattr(logging, level, logging.CRITICAL),
                                   **where)
    except BaseException:  # Ctrl-C, SIGTERM or a failure while the nannies start (issue 31, item 7)
        for half_started in set(SpecCluster._instances) - before:
            _close_quietly(half_started)
        raise
    try:
        return Client(cluster), cluster
    except BaseException:
        _close_quietly(cluster)
        raise


def _close_quietly(cluster):
    """Close a local cluster that may be half started, saying nothing; Dask's own atexit hook then leaves it alone.

    Stopped while its nannies start, ``LocalCluster`` has no object to hand back, and Dask's atexit hook
    (``close_clusters``) would close it at exit with 30-50 lines of "Exception ignored in atexit callback ...
    AssertionError: Status.init" and "Nanny failed to start": closed here, its worker processes ended, and
    marked so that the hook skips it.
    """
    cluster.shutdown_on_close = False  # distributed.deploy.spec.close_clusters skips it
    # the nannies' start-up tasks fail as the cluster closes ("Task exception was never retrieved ... Nanny
    # failed to start"): the command is ending with its own line, asyncio's report of them is noise
    logging.getLogger("asyncio").disabled = True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            cluster.close(timeout=10)
        except BaseException:  # a nanny still starting fails the close's assertion: end its process below
            pass
        for worker in list(getattr(cluster, "workers", {}).values()):
            process = getattr(getattr(worker, "process", None), "process", None)  # Nanny -> WorkerProcess -> process
            try:
                if process is not None and process.is_alive():
                    process.terminate()
                    process.join(5)
            except BaseException:
                pass


def execute(plan, todo, options, on_row, stream=None, hooks=None):
    """Compute ``todo`` (tasks of ``plan``) on Dask; ``on_row(row)`` for each point's final row.

    ``hooks`` (for the benchmark): {'on_start': f(client) when the workers are ready and the first points go out,
    'before_close': f(client) after the last point}.

    Returns {'workers': distinct worker processes used, 'restarts', 'retries', 'wall_s'}.
    """
    from distributed import wait

    from .worker import SystemPlugin, run_point

    stream = stream or sys.stderr
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread
        previous = None
    client = cluster = None
    bar = None
    inflight = {}
    pool = ThreadPoolExecutor(1, thread_name_prefix="comanip-recycle")
    plugin_name = None
    start = time.perf_counter()
    stats = {"restarts": 0, "retries": 0, "pids": set()}
    # a local cluster's workers write only into this folder, removed when the cluster is closed (also at Ctrl-C,
    # SIGTERM: a worker killed by its nanny runs no clean-up of its own)
    scratch = None if options.scheduler else tempfile.mkdtemp(prefix="comanip_sweep_cluster_")
    try:
        client, cluster = _client(options, stream, scratch, len(todo))
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            raise SweepError(f"no worker joined {options.scheduler or 'the local cluster'} within "
                             f"{WORKER_WAIT_S:.0f} s") from None
        plugin = SystemPlugin(plan.digest, plan.payload)
        plugin_name = plugin.name
        client.register_plugin(plugin, name=plugin_name)
        where = options.scheduler or f"a local cluster of {len(client.nthreads())} worker processes"
        print(f"sweep: running on {where}", file=stream)
        bar = _progress(len(todo), options, stream)
        hooks = hooks or {}
        if "on_start" in hooks:
            hooks["on_start"](client)
        counts = collections.Counter()
        queue = collections.deque((t, 1) for t in todo)
        assigned = collections.Counter()  # worker address -> points given to it in this process's life
        load = collections.Counter()  # worker address -> points in flight
        restarts = {}  # worker address -> its restart (a concurrent future)
        recycle = options.recycle_after if options.recycle_after and options.recycle_after > 0 else None
        seq = 0
        lost = collections.Counter()  # point -> times the worker it was given to vanished before its result came

        def record(row):
            on_row(row)
            counts[row.get("class") or row["status"]] += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix({c: counts[c] for c in CLASSES if counts[c]}, refresh=False)

        while queue or inflight:
            for addr, fut in list(restarts.items()):
                if fut.done():
                    del restarts[addr]
                    if fut.exception() is not None and recycle:
                        recycle = None
                        print(f"sweep: workers are not recycled (restarting {addr} failed: {fut.exception()}); "
                              "start them with a nanny", file=stream)
            workers = client.nthreads()
            # A point whose worker is gone (killed, recycled, lost with its machine) before its result came
            # back is given to another: it is pinned to its worker, so Dask would wait for that one forever.
            for fut, (task, attempt, addr) in list(inflight.items()):
                if addr not in workers and fut.status != "error":
                    del inflight[fut]
                    load[addr] -= 1
                    fut.cancel()
                    lost[task["point"]] += 1
                    if lost[task["point"]] >= MAX_LOST:
                        record({"point": task["point"], "status": "failed", "attempts": attempt,
                                "message": f"its worker process was lost {MAX_LOST} times while it ran or waited "
                                "(does this point kill the process?)"})
                    else:
                        queue.appendleft((task, attempt))
            for addr, nthreads in workers.items():
                if addr in restarts:
                    continue
                while queue and load[addr] < nthreads + 1 and (recycle is None or assigned[addr] < recycle):
                    task, attempt = queue.popleft()
                    seq += 1
                    fut = client.submit(run_point, task, key=f"comanip-point-{task['point']}-{attempt}-{seq}-"
                                        f"{plan.fingerprint}", workers=[addr], allow_other_workers=False, pure=False)
                    inflight[fut] = (task, attempt, addr)
                    assigned[addr] += 1
                    load[addr] += 1
                if recycle and queue and assigned[addr] >= recycle and load[addr] == 0:
                    restarts[addr] = pool.submit(client.restart_workers, [addr], timeout=WORKER_WAIT_S)
                    stats["restarts"] += 1
            if not inflight:
                if not workers and not restarts:
                    try:
                        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
                    except TimeoutError:
                        raise SweepError("every worker is gone and none came back within "
                                         f"{WORKER_WAIT_S:.0f} s") from None
                elif queue:
                    time.sleep(0.05)  # the workers are being restarted
                continue
            try:
                done, _ = wait(list(inflight), timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:  # none finished within the second: look at the workers again
                continue
            for fut in done:
                task, attempt, addr = inflight.pop(fut)
                load[addr] -= 1
                if fut.status == "finished":
                    try:  # the result is fetched from the worker, which may have died since
                        row = fut.result(timeout=10)
                    except Exception:  # then the check above gives the point to another worker
                        inflight[fut] = (task, attempt, addr)
                        load[addr] += 1
                        continue
                elif fut.status == "error":  # Dask gave up on it
                    exc = fut.exception()
                    row = {"point": task["point"], "status": "failed", "message": f"{type(exc).__name__}: {exc}"}
                else:  # cancelled (by the scheduler): another try
                    queue.appendleft((task, attempt))
                    continue
                fut.release()
                row["attempts"] = attempt
                if row.get("worker_pid"):
                    stats["pids"].add((row.get("worker"), row["worker_pid"]))
                if row["status"] == "failed" and attempt < 2:
                    queue.appendleft((task, attempt + 1))
                    stats["retries"] += 1
                    continue
                record(row)
        if "before_close" in hooks:
            hooks["before_close"](client)
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            if inflight:
                try:
                    client.cancel(list(inflight), force=True)
                except Exception:
                    pass
            pool.shutdown(wait=False, cancel_futures=True)
            if plugin_name is not None and options.scheduler:
                try:  # leave nothing behind on a cluster that outlives the sweep
                    client.unregister_worker_plugin(plugin_name)
                except Exception:
                    pass
            try:
                client.close(timeout=30)
            except Exception:
                pass
        if cluster is not None:
            try:
                cluster.close(timeout=30)
            except Exception:
                pass
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return {"workers": len(stats["pids"]), "restarts": stats["restarts"], "retries": stats["retries"],
            "wall_s": time.perf_counter() - start}
