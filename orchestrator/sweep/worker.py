"""What runs on a Dask worker: one point of a sweep, and the plugin that brings the system there.

``SystemPlugin`` carries the system (its plain data model, ``system.ssd.System``)
and the bytes of its FMUs.  Dask installs a registered plugin on every worker,
also on workers that join or are restarted later, so a sweep runs unchanged on
a LocalCluster or on a cluster on other machines (which need comanip installed,
not the files).  Each worker writes the FMUs once into a folder of its own and
keeps them: the master extracts each FMU once per process and content
(``cosim.master``), so points after the first reuse the extracted FMUs.

``run_point(task)`` co-simulates one point and returns its row (a dict): the
metrics of ``cosim.metrics.mode_metrics`` (whatever keys it has), ``status``
(ok / diverged / failed), ``message``, ``wall_s`` and the worker.  It never
raises for a point's own failure: a failing point is a row, not a lost task.
The status comes from the error's fields (``errors.SimulationError.kind``, the
in-process loop's exceptions' ``fault``), never from its message.
"""

import json
import math
import os
import pickle
import shutil
import signal
import tempfile
import time
from pathlib import Path

__all__ = ["SystemPlugin", "run_point", "system_payload", "status_of", "FAULTS_ENV"]

_SYSTEMS = {}  # digest -> System with its FMUs in this worker's folder
_STATE = {"points": 0}  # points this process has run (a recycled worker starts again at 0)

# Fault injection for the tests (JSON): {"crash_once": [point, marker file]} kills the worker process that
# first runs that point; {"hold": [point, file]} makes that point wait (at most 120 s) until the file exists.
FAULTS_ENV = "COMANIP_SWEEP_FAULTS"


def system_payload(system, with_fmus=True):
    """(digest, bytes) of a system and its FMUs, for ``SystemPlugin``; FMUs found as the master finds them."""
    import copy
    import hashlib

    from ..cosim.master import resolve_fmu

    system = copy.deepcopy(system)
    fmus = {}
    for i, comp in enumerate(system.components.values()):
        if with_fmus:
            name = f"{i:02d}_{Path(comp.source).name}"
            fmus[name] = Path(resolve_fmu(system, comp)).read_bytes()
            comp.source = f"fmus/{name}"
    system.base_dir = None
    system.ssd_path = None
    data = pickle.dumps({"system": system, "fmus": fmus}, protocol=4)
    return hashlib.sha256(data).hexdigest()[:20], data


def _install(digest, data, folder):
    payload = pickle.loads(data)
    system = payload["system"]
    (Path(folder) / "fmus").mkdir(parents=True, exist_ok=True)
    for name, blob in payload["fmus"].items():
        if Path(name).name != name:  # written by system_payload: a plain file name
            raise ValueError(f"bad FMU name {name!r} in the sweep's system")
        (Path(folder) / "fmus" / name).write_bytes(blob)
    system.base_dir = Path(folder)
    _SYSTEMS[digest] = system
    return system


try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover - distributed is a dependency of the sweep
    WorkerPlugin = object


class SystemPlugin(WorkerPlugin):
    """A worker plugin: the system and its FMUs, written into a folder of the worker's own at setup."""

    idempotent = True

    def __init__(self, digest, data):
        self.digest, self.data = digest, data
        self.name = f"comanip-sweep-{digest}"
        self.folder = None

    def setup(self, worker=None):
        if self.digest in _SYSTEMS:
            return
        self.folder = tempfile.mkdtemp(prefix=f"comanip_sweep_{self.digest[:8]}_")
        _install(self.digest, self.data, self.folder)

    def teardown(self, worker=None):
        _SYSTEMS.pop(self.digest, None)
        if self.folder:
            shutil.rmtree(self.folder, ignore_errors=True)


def status_of(kind, while_stepping):
    """A point's status from its error's kind: 'diverged' for a fault in the loop while it stepped, else 'failed'."""
    from ..errors import DIVERGED, INPUT

    return "diverged" if while_stepping and kind in (DIVERGED, INPUT) else "failed"


def _fault_injection(point):
    spec = os.environ.get(FAULTS_ENV)
    if not spec:
        return
    faults = json.loads(spec)
    if "crash_once" in faults:
        k, marker = faults["crash_once"]
        if k == point and not os.path.exists(marker):
            Path(marker).write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
    if "hold" in faults:
        k, release = faults["hold"]
        if k == point:
            end = time.monotonic() + 120.0
            while not os.path.exists(release) and time.monotonic() < end:
                time.sleep(0.05)


def _worker_name():
    try:
        from distributed import get_worker

        return get_worker().address
    except Exception:  # not in a Dask worker (a direct call)
        return "local"


def _simulate(task, params):
    """The point's Result; raises on failure (SimulationError, or the in-process loop's own errors)."""
    if task["in_process"]:
        from ..cosim.closed_loop import simulate_closed_loop

        t0 = time.perf_counter()
        r = simulate_closed_loop(params, stop_time=task["stop_time"], h=task["step"], scheme=task["scheme"])
        wall = time.perf_counter() - t0
        r.info.update(wall_time_s=wall, real_time_factor=task["stop_time"] / wall if wall > 0 else float("inf"))
        return r
    from ..cosim.master import MasterOptions
    from ..session.session import run_mode

    system = _SYSTEMS.get(task["digest"])
    if system is None:
        raise RuntimeError(f"this worker has no system {task['digest']} (its plugin was not set up)")
    # the session's mode runner, as comanip run's and comanip.simulate's (no output folder: the row is the result)
    return run_mode(system, MasterOptions(step_size=task["step"], stop_time=task["stop_time"], scheme=task["scheme"],
                                          parameters=params, loop=task.get("loop")))


def floquet_radius(params, scheme, step):
    """The spectral radius of the full-cycle monodromy (``comanip design floquet``) at the point's own parameters:
    its final mass (Plant.m_final, the load the run settles with), its macro step ``step`` [s] (= its
    Controller.h), its host delay (this master: 0 Gauss-Seidel, 1 Jacobi), its compensation and every other
    Plant, Human and Controller parameter of the point; None if it cannot be computed (a Controller.h that is
    not the step, a loop or parameters it cannot linearise, a load with no final mass: Plant.m_law a square wave
    or a table)."""
    from comanip.controller.design.floquet import LoopSpec, spectral_radius
    from comanip.plant.parameters import PLANT_PARAMETERS

    if int(params.get("Plant.m_law", PLANT_PARAMETERS["m_law"][0])) != 0:
        return None  # no mass the run settles with: docs/stability.md, "Time-varying loads" (design certify)

    D = 1 if scheme == "jacobi" else 0
    mass = params.get("Plant.m_final", PLANT_PARAMETERS["m_final"][0])
    own = {k: v for k, v in params.items() if k.partition(".")[0] in ("Plant", "Human", "Controller")}
    own.setdefault("Controller.h", step)
    try:
        spec = LoopSpec(m=mass, D=D, D_hat=int(params.get("Controller.delay_steps", D)), h=step, parameters=own)
        return spectral_radius(spec)
    except (ArithmeticError, ValueError, KeyError, TypeError):  # a loop or parameters it cannot linearise
        return None


def run_point(task):
    """Co-simulate one point; returns its row {point, status, message, metrics..., wall_s, worker, worker_pid}.

    ``task``: {point, params (every parameter, 'Component.name': value), scheme, stop_time [s],
    step [s], in_process, digest}.
    """
    from comanip.plant.validation import ParameterError

    from ..errors import SimulationError
    from ..scenario.run import run_metrics
    from .classes import point_class

    start = time.perf_counter()
    _fault_injection(task["point"])
    _STATE["points"] += 1
    params = task["params"]
    row = {"point": task["point"], "status": "ok", "message": "", "t_end_s": None, "metrics": None}
    try:
        result = _simulate(task, params)
        row["t_end_s"] = float(result.time[-1])
        row["metrics"] = run_metrics(result, params)
        if not all(math.isfinite(v) for v in result.data[-1]):
            row["status"], row["message"] = "diverged", "the result is not finite"
    except SimulationError as exc:
        partial = exc.result
        # a fault while stepping is a diverging loop; one while loading or initialising is a failure
        row["status"] = status_of(exc.kind, exc.call == "fmi2DoStep")
        row["message"] = str(exc)
        if partial is not None and len(partial):
            row["t_end_s"] = float(partial.time[-1])
    except (ArithmeticError, ParameterError, KeyError, ValueError) as exc:  # the in-process loop's own errors
        message = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
        row["status"] = status_of(getattr(exc, "fault", None), isinstance(exc, ArithmeticError))
        row["message"] = message
        if row["status"] == "diverged" and getattr(exc, "time", None) is not None:
            row["t_end_s"] = exc.time
    except Exception as exc:  # anything else is this point's failure, not the sweep's
        row["status"], row["message"] = "failed", f"{type(exc).__name__}: {exc}"
    if task.get("floquet"):
        row["floquet_radius"] = floquet_radius(params, task["scheme"], task["step"])
    row["class"] = point_class(row["status"], row["metrics"], row.get("floquet_radius"))
    row["wall_s"] = time.perf_counter() - start
    row["worker"] = _worker_name()
    row["worker_pid"] = os.getpid()
    row["worker_points"] = _STATE["points"]
    return row
