"""Fixed-step co-simulation master on fmpy.

Time is k h with an integer k.  Gauss-Seidel (default, in the system's order:
the samplers, then the plant) or Jacobi.  Each step, each FMU gets one set call
and one get call per value type it has connected (Real, and Integer/Boolean only
where such connections exist), straight through fmpy's ctypes bindings with
arrays allocated once.

A row of the result at t_k holds the outputs the last FMU in the order held its
inputs from during [t_k, t_{k+1}): for Gauss-Seidel the earlier FMUs' outputs
after their step from t_k and the last FMU's outputs at t_k; for Jacobi every
FMU's outputs at t_k.  The last row (t_N) repeats the held outputs.
"""

import atexit
import ctypes
import gc
import os
import shutil
import signal
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import INTERRUPTED, PARAMETER, SETUP, SimulationError
from ..fmi_version import FMI3_CALLS, fmi_major, read_description
from ..system.rules import arrow, connection_problems
from ..system.ssd import Connector
from .compiled import Unsupported, compiled_loop, operations
from .engine import compile_loop
from .fmu_messages import FmuMessage, failure
from .loop_build import choose_loop, library, say_once
from .realtime import RealTime
from .results import Result

try:
    from fmpy.fmi1 import FMICallException
except ImportError:  # pragma: no cover - fmpy is a dependency
    FMICallException = Exception

__all__ = ["CoSimulation", "SimulationError", "MasterOptions", "resolve_fmu", "fmi2_callbacks", "DELAY_PARAMETER"]


@dataclass
class MasterOptions:
    step_size: float = None  # default: the system's
    stop_time: float = None
    start_time: float = None
    scheme: str = None  # gauss-seidel | jacobi (default: the system's, else gauss-seidel)
    output_interval: int = 1
    real_time: bool = False  # pace steps to wall time: step k starts at the run's start + k h (docs/real-time.md)
    late_budget: float = None  # real time: a step that starts later than this [s] is an overrun (default: h)
    cpu: int = None  # real time: pin the process to this CPU (os.sched_setaffinity)
    rt_priority: int = None  # real time: SCHED_FIFO with this priority (1..99) where permitted
    progress: object = None  # callable(k, n) called every ~1 % of the run
    loop: str = None  # python | compiled (default: compiled where every FMU is native; docs/design.md)
    parameters: dict = field(default_factory=dict)  # {'Component.name': value} over the system's


def resolve_fmu(system, comp):
    """Path of a component's FMU (``fmu_build.find_fmu``: comanip's own built if needed); SimulationError if none."""
    from ..fmu_build import find_fmu

    path = find_fmu(system.base_dir, comp.source)
    if path is None:
        looked = Path(system.base_dir or ".") / comp.source
        raise SimulationError(f"component {comp.name}: FMU {comp.source!r} not found (looked for {looked})",
                              kind=SETUP, component=comp.name)
    return path


DELAY_PARAMETER = "delay_steps"  # an Integer parameter by this name is set to the host delay (docs/design.md)

_TYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}  # system.rules.CONNECTABLE_TYPES


# fmpy's native logger proxy keeps ONE global Python logger (the last one given to
# addLoggerProxy); a logger per instance would leave the others dangling once
# collected.  So there is one logger for the process, dispatching on the
# componentEnvironment each instance's callbacks carry.
_LOG_SINKS = {}
_LOGGER = None
_next_sink = iter(range(1, 1 << 62))


def _dispatch(env, instance, status, category, message):
    sink = _LOG_SINKS.get(env or 0)
    text = message.decode("utf-8", "replace") if message else ""
    if sink is not None:
        sink[1].append(FmuMessage(sink[0], status, text, category.decode("utf-8", "replace") if category else ""))


def fmi2_callbacks(name, log):
    """fmi2CallbackFunctions whose log messages land in ``log`` as ``FmuMessage(component, status, text, category)``.

    Through the process's one logger (above): use these for any FMU this process
    instantiates with fmpy, whose default callbacks can leave that logger dangling.
    """
    global _LOGGER
    from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    if _LOGGER is None:
        _LOGGER = fmi2CallbackLoggerTYPE(_dispatch)
    key = next(_next_sink)
    _LOG_SINKS[key] = (name, log)
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = defaultCallbacks.allocateMemory
    cb.freeMemory = defaultCallbacks.freeMemory
    cb.componentEnvironment = key
    addLoggerProxy(ctypes.byref(cb))
    return cb


_EXTRACTED = {}
_DESCRIPTIONS = {}  # _file_key -> the FMU's ModelDescription (read only), once per process and FMU content


def _file_key(path):
    """(real path, size, modification time [ns]) of a file: a changed FMU file is another key."""
    st = os.stat(path)
    return os.path.realpath(path), st.st_size, st.st_mtime_ns


def _description(fmu_path):
    """The FMU's model description, parsed once per process and FMU content (a sweep's points share it)."""
    key = _file_key(fmu_path)
    md = _DESCRIPTIONS.get(key)
    if md is None:
        md = _DESCRIPTIONS[key] = read_description(fmu_path)
    return md


def _extracted(fmu_path):
    """The folder an FMU is extracted to, once per process and FMU content.

    Reused by later instances (a sweep does not unzip again) and removed only at
    interpreter exit, after every instance has been freed: with pythonfmu 0.7.0 a
    slave module cached from a deleted folder crashed the next fmi2Instantiate
    (comanip's slaves also forget their module, but other pythonfmu FMUs may not).
    """
    from fmpy import extract

    key = _file_key(fmu_path)
    folder = _EXTRACTED.get(key)
    if folder is None or not os.path.isdir(folder):
        if not _EXTRACTED:
            atexit.register(_remove_extracted)
        folder = _EXTRACTED[key] = extract(str(fmu_path), unzipdir=tempfile.mkdtemp(prefix="comanip_fmu_"))
    return folder


def _remove_extracted():
    for folder in _EXTRACTED.values():
        shutil.rmtree(folder, ignore_errors=True)


class _Instance:
    """One loaded FMU: its variables by name, its value arrays for connected inputs and recorded outputs."""

    def __init__(self, name, fmu_path, log):
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        self.md = _description(fmu_path)
        self.fmi = fmi_major(self.md)
        if self.md.coSimulation is None:
            raise SimulationError(f"component {name}: {fmu_path} is not a co-simulation FMU", kind=SETUP,
                                  component=name)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.unzipdir = _extracted(fmu_path)
        self.messages = log

        if self.fmi == 3:
            self._instantiate_fmi3(name, log)
        else:
            self.callbacks = fmi2_callbacks(name, log)
            self.sink = self.callbacks.componentEnvironment
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=False)
            f = self.fmu._functions
            self.c_do_step = f["fmi2DoStep"]
            self.c_get = {"Real": f["fmi2GetReal"], "Integer": f["fmi2GetInteger"], "Boolean": f["fmi2GetBoolean"]}
            self.c_set = {"Real": f["fmi2SetReal"], "Integer": f["fmi2SetInteger"], "Boolean": f["fmi2SetBoolean"]}
            self.setters = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                            "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}
        self.component = self.fmu.component
        self.inputs = {}  # type -> list of names
        self.outputs = {}  # type -> list of names

    def _instantiate_fmi3(self, name, log):
        """An FMI 3.0 co-simulation instance (fmpy's FMU3Slave), its calls in the FMI 2.0 shapes the loop makes.

        The loop calls ``set(comp, vr, n, values)``, ``get(...)`` and ``do_step(comp, t, h, flag)``;
        FMI 3.0's fmi3Set/Get<Type> take the values' count too and fmi3DoStep four results
        (eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime), kept here.
        These adapters are Python functions around the C calls, for the calls outside the step loop;
        the generated loop (``engine``) calls the C functions themselves (``raw3``) with FMI 3.0's
        arguments.
        """
        from fmpy.fmi3 import FMU3Slave, fmi3Boolean

        def on_message(env, status, category, message):
            text = message.decode("utf-8", "replace") if message else ""
            log.append(FmuMessage(name, status, text, category.decode("utf-8", "replace") if category else ""))

        self.sink = None
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=False, logMessage=on_message)
        self.log_callback = self.fmu.logMessage  # fmpy keeps it too; held here for the instance's life
        f = self.fmu._functions

        def counted(function):
            raw = _raw(function)
            return lambda comp, vr, n, values: raw(comp, vr, n, values, n)

        self.c_get = {kind: counted(f[f"fmi3Get{FMI3_CALLS[kind]}"]) for kind in ("Real", "Integer", "Boolean")}
        self.c_set = {kind: counted(f[f"fmi3Set{FMI3_CALLS[kind]}"]) for kind in ("Real", "Integer", "Boolean")}
        raw_step = _raw(f["fmi3DoStep"])
        results = (fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), ctypes.c_double())
        refs = tuple(ctypes.byref(r) for r in results)
        self.step_results = results
        # for the generated loop: the C calls as they are (the value counts and doStep's results passed there)
        self.raw3 = {"set": {kind: f[f"fmi3Set{FMI3_CALLS[kind]}"] for kind in ("Real", "Integer", "Boolean")},
                     "get": {kind: f[f"fmi3Get{FMI3_CALLS[kind]}"] for kind in ("Real", "Integer", "Boolean")},
                     "step": f["fmi3DoStep"], "results": refs}

        def do_step(comp, t, h, no_set_prior):
            return raw_step(comp, t, h, no_set_prior, *refs)

        self.c_do_step = do_step
        self.setters = {"Real": self.fmu.setFloat64, "Integer": self.fmu.setInt32,
                        "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}

    def enter_initialisation(self, start, stop):
        """fmi2SetupExperiment + fmi2EnterInitializationMode, or fmi3EnterInitializationMode (start, stop [s])."""
        if self.fmi == 3:
            self.fmu.enterInitializationMode(startTime=start, stopTime=stop)
        else:
            self.fmu.setupExperiment(startTime=start, stopTime=stop)
            self.fmu.enterInitializationMode()

    def variable(self, name, where):
        v = self.variables.get(name)
        if v is None:
            raise SimulationError(f"{where}: component {self.name} has no variable {name!r}", kind=PARAMETER,
                                  component=self.name, parameter=name)
        return v

    def freeze(self, outputs=None, offset=0):
        """Allocate the value arrays once the connected inputs and outputs are known.

        outputs: the system's array of every Real output (``CoSimulation._allocate``); this
        instance's Real outputs are the slice from ``offset`` on.
        """
        self.in_vr, self.in_val, self.out_vr, self.out_val = {}, {}, {}, {}
        self.out_offset = offset
        for kind, names in self.inputs.items():
            ctype = _TYPES[kind]
            self.in_vr[kind] = (ctypes.c_uint * len(names))(*[self.variables[n].valueReference for n in names])
            self.in_val[kind] = (ctype * len(names))()
        for kind, names in self.outputs.items():
            ctype = _TYPES[kind]
            self.out_vr[kind] = (ctypes.c_uint * len(names))(*[self.variables[n].valueReference for n in names])
            if kind == "Real" and outputs is not None:
                self.out_val[kind] = (ctype * len(names)).from_buffer(outputs, offset * ctypes.sizeof(ctype))
            else:
                self.out_val[kind] = (ctype * len(names))()

    def set_parameter(self, name, value, where):
        v = self.variable(name, where)

        def refused(text):
            return SimulationError(f"{where}: {text}", kind=PARAMETER, component=self.name, parameter=name)

        if v.causality not in ("parameter", "input") or v.variability == "constant":
            raise refused(f"{self.name}.{name} is a {v.causality}, not a parameter")
        try:
            if v.type == "Real":
                self.setters["Real"]([v.valueReference], [float(value)])
            elif v.type == "Integer":
                if float(value) != int(float(value)):
                    raise ValueError
                self.setters["Integer"]([v.valueReference], [int(float(value))])
            elif v.type == "Boolean":
                self.setters["Boolean"]([v.valueReference], [bool(value)])
            elif v.type == "String":
                if not isinstance(value, str):
                    raise ValueError
                self.setters["String"]([v.valueReference], [value])
            else:
                raise refused(f"{self.name}.{name} has unsupported type {v.type}")
        except (TypeError, ValueError):
            raise refused(f"{self.name}.{name} = {value!r} is not a valid {v.type}") from None
        except FMICallException as exc:
            raise refused(f"the FMU refused {self.name}.{name} = {value!r} ({exc})") from None


def _runs(plan):
    """Plain transfers (di, src, si) grouped into contiguous runs (d0, d1, src, s0, s1) for slice copies."""
    runs = []
    for di, src, si, _, _ in sorted(plan, key=lambda p: p[0]):
        if runs and runs[-1][2] is src and runs[-1][1] == di and runs[-1][4] == si:
            d0, _, _, s0, _ = runs[-1]
            runs[-1] = (d0, di + 1, src, s0, si + 1)
        else:
            runs.append((di, di + 1, src, si, si + 1))
    return tuple(runs)


def _raw(function):
    """The same C function without argtypes (arguments must be ctypes objects or ints), keeping the GIL.

    Keeping the GIL (a PYFUNCTYPE prototype) saves the release/re-acquire round
    trip per call that a Python FMU's wrapper would undo at once anyway.
    """
    if not isinstance(function, ctypes._CFuncPtr):
        return function  # an adapter of an FMI 3.0 call (_Instance._instantiate_fmi3): a Python function already
    proto = ctypes.PYFUNCTYPE(ctypes.c_int)
    f = proto(ctypes.cast(function, ctypes.c_void_p).value)
    f.argtypes = None
    return f


class CoSimulation:
    """Load a System's FMUs, co-simulate, free.  Use as a context manager or call ``close``."""

    def __init__(self, system, options=None):
        self.system = system
        self.options = options or MasterOptions()
        self.log = []
        self.instances = {}
        self.closed = False
        try:
            self._load()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ setup
    def _load(self):
        sysm, opt = self.system, self.options
        self.h = opt.step_size or sysm.step_size
        if not self.h or self.h <= 0:
            raise SimulationError("no macro step: the system has no step size and none was given", kind=SETUP)
        self.t0 = opt.start_time if opt.start_time is not None else (sysm.start_time or 0.0)
        stop = opt.stop_time if opt.stop_time is not None else sysm.stop_time
        if stop is None or stop <= self.t0:
            raise SimulationError(f"stop time {stop!r} must be after the start time {self.t0!r}", kind=SETUP)
        self.n_steps = int(round((stop - self.t0) / self.h))
        self.scheme = opt.scheme or sysm.scheme or "gauss-seidel"
        if self.scheme not in ("gauss-seidel", "jacobi"):
            raise SimulationError(f"scheme {self.scheme!r}: gauss-seidel or jacobi", kind=SETUP)
        order = sysm.order or list(sysm.components)
        for name in order:
            comp = sysm.components[name]
            path = resolve_fmu(sysm, comp)
            try:
                self.instances[name] = _Instance(name, path, self.log)
            except SimulationError:
                raise
            except Exception as exc:  # fmpy: unreadable model description, missing binary, failed instantiate
                raise SimulationError(f"component {name}: cannot load {path}: {exc}", kind=SETUP,
                                      component=name) from None
        self.order = [self.instances[n] for n in order]
        self._plan_connections()
        self._allocate()
        self._build_transfers()
        self._initialise()
        self.loop, self.loop_reason = self._decide_loop()

    def _decide_loop(self):
        """(loop, reason): "compiled" or "python" for this system (docs/design.md, "The stepping loop").

        ``choose_loop``'s rule, then whether the compiled loop is built here (else said once) and steps this
        system (every output Real, factor/offset transfers on Reals only).
        """
        loop, reason = choose_loop(self.options.loop, self.order)
        if loop != "compiled":
            return loop, reason
        lib, why = library()
        if lib is None:
            say_once(f"note: the compiled loop is not available ({why}): the Python loop runs")
            return "python", f"the compiled loop is not available here: {why}"
        plan, arrays, fmi3 = self._loop_plan()
        try:
            if not self.contiguous:
                raise Unsupported("outputs that are not Real (a row built value by value)")
            operations(plan, arrays, self.scheme == "jacobi", fmi3)
        except Unsupported as exc:
            return "python", f"the compiled loop does not step {exc}"
        return loop, reason

    def loop_record(self):
        """metrics.json's provenance of the step loop: {"loop": "compiled" | "python", "why": ...}."""
        return {"loop": self.loop, "why": self.loop_reason}

    def _allocate(self):
        """One array for every Real output of the system, in the result's column order (SSD order).

        A result row is then one copy of it; an input array that equals a slice of it needs no copy
        (``_build_transfers``).  Where some output is not Real the rows are built value by value.
        """
        comps = [self.instances[name] for name in self.system.components]
        self.contiguous = all(set(inst.outputs) <= {"Real"} for inst in comps)
        total = sum(len(inst.outputs.get("Real", ())) for inst in comps)
        self.outputs = (ctypes.c_double * max(total, 1))()
        offset = 0
        for inst in comps:
            inst.freeze(self.outputs, offset)
            offset += len(inst.outputs.get("Real", ()))

    def _plan_connections(self):
        def connector(component, name):  # the FMU's variable, as the connection rules see it
            v = self.instances[component].variables.get(name)
            return None if v is None else Connector(v.name, v.causality, v.type, v.unit)

        for i, c, problem in connection_problems(self.system, connector):
            raise SimulationError(f"connection {i} ({arrow(c)}): {problem}", kind=SETUP)
        for c in self.system.connections:
            dst = self.instances[c.end_element]
            dst.inputs.setdefault(dst.variables[c.end_connector].type, []).append(c.end_connector)
        # record every output of every component (Real; Integer/Boolean as numbers)
        for inst in self.instances.values():
            for v in inst.md.modelVariables:
                if v.causality == "output" and v.type in _TYPES:
                    inst.outputs.setdefault(v.type, []).append(v.name)

    def _build_transfers(self):
        """For each instance and type: [(dst index, src array, src index, factor, offset)]."""
        for inst in self.order:
            inst.transfers = {}
        for c in self.system.connections:
            src, dst = self.instances[c.start_element], self.instances[c.end_element]
            kind = src.variables[c.start_connector].type
            si = src.outputs[kind].index(c.start_connector)
            di = dst.inputs[kind].index(c.end_connector)
            dst.transfers.setdefault(kind, []).append((di, src.out_val[kind], si, c.factor, c.offset))
        # an input array that is one source's outputs in the same order is that slice of the outputs: no copy
        self.zero_copy = []
        for inst in self.order:
            plan = inst.transfers.get("Real")
            if not plan or any(f is not None or o is not None for (_, _, _, f, o) in plan):
                continue
            srcs = {id(src) for (_, src, _, _, _) in plan}
            pairs = sorted((di, si) for (di, _, si, _, _) in plan)
            s0 = pairs[0][1]
            if len(srcs) == 1 and pairs == [(d, s0 + d) for d in range(len(inst.inputs["Real"]))]:
                src = next(i for i in self.instances.values() if i.out_val.get("Real") is plan[0][1])
                n = len(pairs)
                inst.in_val["Real"] = (ctypes.c_double * n).from_buffer(self.outputs, 8 * (src.out_offset + s0))
                inst.transfers["Real"] = []
                self.zero_copy.append(inst.name)
        self.columns = ["time"]
        self.record = []
        for inst in (self.instances[name] for name in self.system.components):  # columns in SSD order
            for kind in ("Real", "Integer", "Boolean"):
                for n in inst.outputs.get(kind, []):
                    self.columns.append(f"{inst.name}.{n}")
                if kind in inst.out_val:
                    self.record.append(inst.out_val[kind])

    def output_delay(self, name):
        """The host delay, in macro steps, that this master gives a sampler's outputs (docs/design.md, "Host delay").

        A sampler (the controller) computes at t_k the outputs meant for [t_k, t_{k+1}).  Jacobi: the
        others read them only at t_{k+1}, 1.  Gauss-Seidel: 0 if every component that reads them is
        stepped after it in the order, else 1.
        """
        if self.scheme == "jacobi":
            return 1
        rank = {inst.name: i for i, inst in enumerate(self.order)}
        late = any(rank[c.end_element] <= rank[name] for c in self.system.connections if c.start_element == name)
        return 1 if late else 0

    def _initialise(self):
        params = dict(self.system.parameters)
        params.update(self.options.parameters)
        # a component that can be told its host's delay (comanip's controller: delay_steps) is told this
        # master's, unless the system or the user set it
        self.applied_delays = {}
        for name, inst in self.instances.items():
            v = inst.variables.get(DELAY_PARAMETER)
            key = f"{name}.{DELAY_PARAMETER}"
            if v is not None and v.causality == "parameter" and v.type == "Integer" and key not in params:
                params[key] = self.applied_delays[key] = self.output_delay(name)
        per = {}
        for key, value in params.items():
            comp, _, name = key.partition(".")
            if comp not in self.instances or not name:
                raise SimulationError(f"parameter {key!r}: no component {comp!r} "
                                      f"(components: {', '.join(self.instances)})", kind=PARAMETER, parameter=key)
            per.setdefault(comp, []).append((name, value))
        for inst in self.order:
            try:
                inst.enter_initialisation(self.t0, self.t0 + self.n_steps * self.h)
            except FMICallException as exc:
                raise self._failure(inst, "fmi2SetupExperiment/fmi2EnterInitializationMode", exc.status,
                                    cause=exc) from None
            for name, value in per.get(inst.name, []):
                inst.set_parameter(name, value, f"parameter {inst.name}.{name}")
        # exchange start values so inputs are consistent, then leave initialisation
        getters = [self._getter(inst) for inst in self.order]
        for get_outputs in getters:
            get_outputs(None)
        for inst in self.order:
            self._setter(inst)(None)
        for inst, get_outputs in zip(self.order, getters):
            try:
                inst.fmu.exitInitializationMode()
            except Exception as exc:
                raise self._failure(inst, "fmi2ExitInitializationMode", getattr(exc, "status", None),
                                    cause=exc) from None
            get_outputs(None)

    # --------------------------------------------------------------- stepping
    def _failure(self, inst, call, status, t=None, cause=None):
        """The SimulationError of a failed FMI call (``fmu_messages.failure``: its fields from the FMU's message)."""
        return failure(inst.name, call, status, self.log, t, cause)

    def _setter(self, inst):
        """A closure ``set_inputs(t)``: each input from its source's output, one fmi2Set<Type> per value type.

        The C functions here and in ``_getter`` and ``_stepper`` are called
        through prototypes without argtypes and with ready-made ctypes
        arguments: fmpy's checked bindings cost ~0.8 us more per call, and a
        step makes nine such calls.  ``t``: for messages (None: initialisation).
        """
        comp = ctypes.c_void_p(inst.component)
        sets = []
        for kind, plan in inst.transfers.items():
            vals = inst.in_val[kind]
            simple = all(f is None for (_, _, _, f, _) in plan)
            sets.append((_raw(inst.c_set[kind]), inst.in_vr[kind], ctypes.c_size_t(len(vals)), vals,
                         _runs(plan) if simple else None, None if simple else plan, kind))
        failure = self._failure

        def set_inputs(t):
            for c_set, vr, n, vals, runs, plan, kind in sets:
                if plan is None:
                    for d0, d1, src, s0, s1 in runs:
                        vals[d0:d1] = src[s0:s1]
                else:
                    for di, src, si, factor, offset in plan:
                        v = src[si]
                        vals[di] = v if factor is None else v * factor + offset
                st = c_set(comp, vr, n, vals)
                if st > 1:
                    raise failure(inst, f"fmi2Set{kind}", st, t)

        return set_inputs

    def _getter(self, inst):
        """A closure ``get_outputs(t)``: every recorded output of one instance, one fmi2Get<Type> per value type."""
        comp = ctypes.c_void_p(inst.component)
        gets = tuple((_raw(inst.c_get[kind]), inst.out_vr[kind], ctypes.c_size_t(len(vals)), vals, kind)
                     for kind, vals in inst.out_val.items())
        failure = self._failure

        def get_outputs(t):
            for c_get, vr, n, vals, kind in gets:
                st = c_get(comp, vr, n, vals)
                if st > 1:
                    raise failure(inst, f"fmi2Get{kind}", st, t)

        return get_outputs

    def _stepper(self, inst, with_get=True):
        """A closure ``step(t, h)``: set the inputs, fmi2DoStep, get the outputs (unless ``with_get`` is False)."""
        comp = ctypes.c_void_p(inst.component)
        do_step = _raw(inst.c_do_step)
        set_inputs = self._setter(inst)
        get_outputs = self._getter(inst) if with_get else None
        failure = self._failure
        c_double = ctypes.c_double
        c_h = c_double(self.h)

        def step(t, h):
            set_inputs(t)
            st = do_step(comp, c_double(t), c_h if h == c_h.value else c_double(h), 1)
            if st > 1:
                raise failure(inst, "fmi2DoStep", st, t)
            if get_outputs is not None:
                get_outputs(t)

        return step

    def run(self):
        """Co-simulate; returns a Result.  On failure or Ctrl-C raises SimulationError with the partial Result."""
        n, h, t0 = self.n_steps, self.h, self.t0
        every = max(1, int(self.options.output_interval))
        pace = self.options.real_time
        n_rows = (n - 1) // every + 2 if n else 1  # the recorded steps and the last row
        data = np.zeros((n_rows, len(self.columns)))
        loop, bound = self._compile_loop(every, pace)
        stride = data.strides[0]
        base = data.ctypes.data + 8  # column 0 is time, filled below
        stop = bound["stop"]
        previous = {}

        def on_signal(signum, frame):
            # Never raise inside an FMU's Python code (pythonfmu would turn it into fmi2Fatal):
            # note the request and stop between steps.  SIGTERM is a request to stop like Ctrl-C.
            stop.append(signum)

        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                previous[sig] = signal.signal(sig, on_signal)
            except ValueError:  # not the main thread
                pass
        rt = RealTime(self.options, h, bound) if pace else None
        if pace:
            rt.prefault(data)
        gc_was_enabled = gc.isenabled()
        # Collected before the loop, not at some moment later: FMU objects freed earlier in this process run their
        # finalizers now (the HIL bridge's closes its link to the target that this run may be talking to).
        # Skipping it (~9 ms in a sweep's worker) was followed by one bridge run of CI's that lost its link's
        # counters message; kept until that is understood.
        gc.collect()
        gc.disable()  # the loop makes no cycles; a collection in the middle of it is jitter
        error = interrupted = failed = None
        start = time.perf_counter()
        try:
            if rt is not None:
                rt.enter()
            outcome = loop(0, n, base)
        finally:
            if rt is not None:
                rt.leave()
            if gc_was_enabled:
                gc.enable()
            for sig, handler in previous.items():
                if handler is not None:  # None: a handler not installed from Python, nothing to restore
                    signal.signal(sig, handler)
        wall = time.perf_counter() - start
        k, where, status, rec = outcome
        if where == "stop":
            interrupted = signal.Signals(stop[0]).name if stop else "SIGINT"
            by = " by SIGTERM" if interrupted == "SIGTERM" else ""
            error = f"interrupted{by} at t = {t0 + k * h:.6g} s (step {k} of {n})"
        elif where is not None:
            component, call = where.split(" ", 1)
            failed = self._failure(self.instances[component], call, status, t0 + k * h)
            error = str(failed)
        rows = (rec - base) // stride
        if self.contiguous:
            ctypes.memmove(base + rows * stride, self.outputs, ctypes.sizeof(self.outputs))
        else:
            if rows:
                data[:rows, 1:] = bound["rows_out"]
            data[rows, 1:] = self._row_values()
        data = data[:rows + 1]
        data[:rows, 0] = t0 + (np.arange(rows) * every) * h  # k h with the integer k, as the loop computes t
        data[rows, 0] = t0 + k * h
        info = {"steps": k, "wall_time_s": wall, "h": h, "scheme": self.scheme,
                "real_time_factor": (k * h) / wall if wall > 0 else float("inf"), "complete": error is None,
                "zero_copy_inputs": list(self.zero_copy), "loop": self.loop, "loop_reason": self.loop_reason}
        if rt is not None:
            info.update(rt.summary(k))
            self.lateness_s = rt.lateness(k)
        result = Result(self.columns, data, info)
        if error is not None:
            info["error"] = error
            info["interrupted"] = interrupted is not None
            info["signal"] = interrupted
            if failed is not None:
                failed.result = result
                raise failed
            raise SimulationError(error, result, kind=INTERRUPTED, time=t0 + k * h)
        if self.options.progress is not None:
            self.options.progress(n, n)
        return result

    def _row_values(self):
        """The recorded outputs now, in column order (the slow way, for systems with non-Real outputs)."""
        values = []
        for inst in (self.instances[name] for name in self.system.components):
            for kind in ("Real", "Integer", "Boolean"):
                if kind in inst.out_val:
                    values += inst.out_val[kind][:]
        return values

    def _loop_plan(self):
        """(plan, arrays, fmi3) of the step: ``engine.loop_source``'s plan, the names it binds, the FMI 3.0 indices."""
        plan, arrays, fmi3 = [], {}, []
        for i, inst in enumerate(self.order):
            comp = ctypes.c_void_p(inst.component)
            arrays[f"comp_{i}"] = comp
            raw3 = getattr(inst, "raw3", None)  # an FMI 3.0 component: its C calls, not the adapters
            if raw3 is not None:
                fmi3.append(i)
                arrays.update({f"sr_{i}_{j}": ref for j, ref in enumerate(raw3["results"])})
            arrays[f"step_{i}"] = _raw(raw3["step"] if raw3 else inst.c_do_step)
            copies = []
            for kind, entries in inst.transfers.items():
                simple = all(f is None for (_, _, _, f, _) in entries)
                if simple:
                    for d0, d1, src, s0, s1 in _runs(entries):
                        copies.append((kind, d0, d1, src, s0, s1, None, None))
                else:
                    for di, src, si, f, o in entries:
                        copies.append((kind, di, di + 1, src, si, si + 1, 1.0 if f is None else f,
                                       0.0 if o is None else o))
            for j, (kind, *_rest) in enumerate(copies):
                arrays[f"in_{i}_{j}"] = inst.in_val[kind]
                arrays[f"src_{i}_{j}"] = copies[j][3]
                if copies[j][6] is not None:
                    arrays[f"factor_{i}_{j}"], arrays[f"offset_{i}_{j}"] = copies[j][6], copies[j][7]
            for kind in inst.in_val:
                arrays[f"set_{i}_{kind}"] = _raw(raw3["set"][kind] if raw3 else inst.c_set[kind])
                arrays[f"invr_{i}_{kind}"] = inst.in_vr[kind]
                arrays[f"nin_{i}_{kind}"] = ctypes.c_size_t(len(inst.in_val[kind]))
                arrays[f"inval_{i}_{kind}"] = inst.in_val[kind]
            for kind in inst.out_val:
                arrays[f"get_{i}_{kind}"] = _raw(raw3["get"][kind] if raw3 else inst.c_get[kind])
                arrays[f"outvr_{i}_{kind}"] = inst.out_vr[kind]
                arrays[f"nout_{i}_{kind}"] = ctypes.c_size_t(len(inst.out_val[kind]))
                arrays[f"outval_{i}_{kind}"] = inst.out_val[kind]
            plan.append((inst.name, copies, list(inst.in_val), list(inst.out_val)))
        return plan, arrays, fmi3

    def _compile_loop(self, every, pace):
        """The step loop for this system, scheme and options; (loop, its bound names).

        The compiled loop (``compiled``) where ``_decide_loop`` chose it, else the generated Python loop
        (``engine``); ``self.loop`` and ``self.loop_reason`` say which runs and why.
        """
        plan, arrays, fmi3 = self._loop_plan()
        n = self.n_steps
        progress = self.options.progress
        progress_every = max(1, n // 100) if progress is not None else 0
        bound = {"t0": self.t0, "h": self.h, "ch": ctypes.c_double(self.h), "stop": [], "n_steps": n,
                 "progress": progress, "big": self.outputs, "row_bytes": ctypes.sizeof(self.outputs),
                 "row_stride": 8 * len(self.columns), "row_values": self._row_values, "rows_out": []}
        if pace:
            bound.update(RealTime.bound(self.h, n))
        if self.loop == "compiled":
            self.loop_source = None
            return compiled_loop(library()[0], plan, arrays, self.scheme == "jacobi", fmi3, bound, every,
                                 progress_every, pace, self.contiguous), bound
        loop, self.loop_source = compile_loop(plan, arrays, self.scheme == "jacobi", pace, every, progress_every,
                                              bound, self.contiguous, fmi3)
        return loop, loop.__globals__  # the live names (the real-time schedule's start is set there)

    # ---------------------------------------------------------------- teardown
    def close(self):
        """Terminate and free every instance (results must already be on disk)."""
        if self.closed:
            return
        self.closed = True
        for inst in self.instances.values():
            try:
                inst.fmu.terminate()
            except Exception:
                pass
            try:
                inst.fmu.freeInstance()
            except Exception:
                pass
            if inst.sink is not None:
                _LOG_SINKS.pop(inst.sink, None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
