"""The sweep's Dask setup: the cluster, its configuration, and what runs beside each point on a worker.

The scheduling is Dask's own (issue 31, item 4):

* **retries**: a point whose row says ``failed`` is raised as ``PointFailed`` by ``run_point_or_raise``, so
  that Dask runs it once more (``client.submit(..., retries=RETRIES)``); its last row travels in the
  exception.  Each failed attempt is logged as a Dask event (``EVENT_TOPIC``), from which the client counts
  a point's ``attempts`` and the sweep's retries.
* **lost workers**: Dask re-runs the points of a worker that died (a crash, a SIGKILL, a lost machine) on
  the others; the scheduler's ``distributed.scheduler.allowed-failures`` (``ALLOWED_FAILURES``) says how
  often: a point in flight on ``MAX_LOST`` workers that died is erred with ``KilledWorker`` (its row:
  ``failed``).  A cluster with no worker at all for ``WORKER_WAIT_S`` errs its points
  (``distributed.scheduler.no-workers-timeout``, ``NoWorkerError``).
* **recycling**: Dask's ``distributed.worker.lifetime`` restarts a worker after a time; a sweep's unit is a
  point, so ``RecyclePlugin`` (a worker plugin) counts the points a worker process has begun and, after
  ``--recycle-after N``, takes it out of the scheduler's pool (its status ``closing_gracefully``: no new
  point starts there) and, once its last result has been fetched, calls the worker's own
  ``close_gracefully(restart=True)``, the call Dask's lifetime makes: its nanny starts a fresh process.

Only a ``LocalCluster``'s scheduler takes ``SCHEDULER_CONFIG`` from here; an existing cluster
(``--scheduler``) keeps its own (Dask's defaults: allowed-failures 3, no timeout without workers).
"""

import logging
import os
import warnings

__all__ = ["WORKER_CONFIG", "SCHEDULER_CONFIG", "RETRIES", "MAX_LOST", "ALLOWED_FAILURES", "WORKER_WAIT_S",
           "EVENT_TOPIC", "LOG_ENV", "PointFailed", "run_point_or_raise", "RecyclePlugin", "start_client",
           "close_quietly"]

RETRIES = 1  # a point whose row says failed is run once more (its attempts: 2)
MAX_LOST = 3  # a point whose worker process died this often while it held the point is recorded as failed
ALLOWED_FAILURES = MAX_LOST - 1  # Dask errs a task once more than this many of its workers died
WORKER_WAIT_S = 120.0  # how long to wait for the first worker, and how long a cluster may have none
EVENT_TOPIC = "comanip-sweep"  # the workers' events: {"sweep": key token, "point": k, "what": "failed"|...}
LOG_ENV = "COMANIP_SWEEP_LOG"  # the local cluster's log level (default CRITICAL: quiet), e.g. INFO to see it work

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
# The local cluster's scheduler (in this process): lost workers, no workers.
SCHEDULER_CONFIG = {
    "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
    "distributed.scheduler.no-workers-timeout": f"{WORKER_WAIT_S:.0f}s",
}


class PointFailed(Exception):
    """A point whose row says ``failed``, raised on its worker so that Dask retries it; ``row`` is that row."""

    def __init__(self, row):
        super().__init__(row)
        self.row = row

    def __str__(self):
        return str(self.row.get("message", ""))


def run_point_or_raise(task, sweep):
    """``worker.run_point(task)``; a failed row is logged (event ``EVENT_TOPIC``) and raised as PointFailed."""
    from .worker import run_point

    row = run_point(task)
    if row["status"] == "failed":
        _log_event({"sweep": sweep, "point": task["point"], "what": "failed"})
        raise PointFailed(row)
    return row


def _log_event(msg):
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not on a Dask worker (a direct call)
        return
    worker.log_event(EVENT_TOPIC, msg)


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover - distributed is a dependency of the sweep
    WorkerPlugin = object


class RecyclePlugin(WorkerPlugin):
    """Restart a worker process (through its nanny) after it has begun ``after`` points of the sweep ``sweep``.

    Counted here: the tasks of this sweep (keys ending in ``sweep``) that went to ``executing``.  At the
    ``after``-th, the worker leaves the scheduler's pool; once it runs and holds nothing (its last result
    fetched by the client), ``Worker.close_gracefully(restart=True)``.  A worker without a nanny is not
    recycled (it would not come back): an event says so.
    """

    idempotent = True

    def __init__(self, sweep, after):
        self.sweep, self.after = sweep, after
        self.name = f"comanip-recycle-{sweep}"
        self.worker = None
        self.begun = 0
        self.spent = False

    def setup(self, worker):
        self.worker = worker
        self.begun, self.spent = 0, False

    def transition(self, key, start, finish, **kwargs):
        if not isinstance(key, str) or not key.endswith(self.sweep) or self.worker is None:
            return
        if finish == "executing":
            self.begun += 1
            if self.begun >= self.after and not self.spent:
                self.spent = True
                self.worker.loop.add_callback(self._leave_pool)
        elif self.spent and finish in ("released", "forgotten"):
            self.worker.loop.add_callback(self._close_if_idle)

    def _leave_pool(self):
        from distributed.core import Status

        worker = self.worker
        if worker is None:
            return
        if not worker.nanny:
            worker.log_event(EVENT_TOPIC, {"sweep": self.sweep, "what": "no-nanny", "worker": worker.address})
            return
        if worker.status == Status.running:
            worker.status = Status.closing_gracefully  # the scheduler gives it no more; no queued point starts
        self._close_if_idle()

    def _close_if_idle(self):
        from distributed.core import Status

        worker = self.worker
        if worker is None or worker.status != Status.closing_gracefully or worker.state.executing or len(worker.data):
            return
        self.worker = None  # once
        worker.log_event(EVENT_TOPIC, {"sweep": self.sweep, "what": "recycled", "worker": worker.address,
                                       "points": self.begun})
        worker.loop.add_callback(self._restart, worker)

    @staticmethod
    async def _restart(worker):
        """The body of ``Worker.close_gracefully(restart=True)`` (which, called on a worker already
        ``closing_gracefully``, only waits for it to close): the scheduler retires the worker (its queued points
        go to others, not counted as lost), then it closes, and its nanny starts a fresh process."""
        import time

        await worker.scheduler.retire_workers(workers=[worker.address], close_workers=False, remove=True,
                                              stimulus_id=f"comanip-recycle-{time.time()}")
        await worker.close(nanny=False, reason="comanip-recycle")


def start_client(scheduler, workers, scratch=None):
    """(client, cluster): of the scheduler address ``scheduler`` (cluster None), or of a LocalCluster of
    ``workers`` processes (one thread each) whose scheduler and workers keep every file they make in
    ``scratch`` (Dask's scratch space, and the workers' TMPDIR: the FMUs they extract, the system's folder).
    Raises OSError/TimeoutError if the scheduler cannot be reached."""
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout=30), None
    import dask

    level = os.environ.get(LOG_ENV, "CRITICAL").upper()
    where, config = {}, {**WORKER_CONFIG, **SCHEDULER_CONFIG}  # the nannies hand the configuration to the workers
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
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=getattr(logging, level, logging.CRITICAL),
                                   **where)
    except BaseException:  # Ctrl-C, SIGTERM or a failure while the nannies start (issue 31, item 7)
        for half_started in set(SpecCluster._instances) - before:
            close_quietly(half_started)
        raise
    try:
        return Client(cluster), cluster
    except BaseException:
        close_quietly(cluster)
        raise


def close_quietly(cluster):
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
