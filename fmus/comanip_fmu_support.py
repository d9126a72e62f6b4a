"""FMI face helpers shared by the comanip slave scripts (runs inside the FMUs; bundled into each).

Every slave script starts by loading this file by path under a name of its own
(``_comanip_support_<hash of its folder and build stamp>``, kept in sys.modules),
the one function no script can delegate: pythonfmu FMUs in one process share one
interpreter, and a plain ``import`` would give every FMU the first one's copy.
Everything else they share is here.

Memory.  pythonfmu 0.7.0's fmi2Instantiate runs the slave script twice (it imports
it, then executes its text again in a namespace of its own: ``findClass`` in
PySlaveInstance.cpp) and never releases what it finds there (a list of the MRO of
every class in that namespace).  So whatever one instance's script run creates and
its classes reach would live for good: ~0.3 MB an instance when every run loaded
this module and defined its classes anew.  Hence one copy of this module, of the
private packages (``load_private``) and of the model class (``model_class``) per
FMU copy and process, shared by all its instances; and the wrapper's ``sys.path``
entry taken off again (``forget_resources_path``).

* ``load_private``: the FMU's own copies of the packages (``comanip.plant``,
  ``comanip.controller``) or single modules it carries in ``resources/comanip_private/``,
  under names of its own, so an FMU runs the code it carries even in a host
  process that has other versions of those packages loaded (comanip's own master).
* ``declare``: registers a variable with its unit and description; pythonfmu
  has no unit attribute, so ``RealWithUnit`` writes it and
  ``add_unit_definitions`` adds the FMI 2.0 ``UnitDefinitions`` they need.

FMI 2.0 or 3.0.  The same module and the same slave scripts make both: an FMU built for
FMI 3.0 (``comanip build --fmi 3``) says so in its build stamp (``comanip_build.json``:
``"fmi": 3``) and this module then stands on pythonfmu3 instead of pythonfmu.  What differs
is only the FMI-facing layer, gathered here: the pythonfmu classes (``Real`` is pythonfmu3's
``Float64``, ``Integer`` its ``Int32``), the names of the calls in messages (``FMI``:
"fmi2"/"fmi3"), the modelDescription's details (``declare_dependencies``, ``fixed_internal_step``)
and how a failed doStep is answered (``ComanipSlave.do_step``).  Every rule (StepClock, the
refusals, the parameter checks of the models) is the same code for both.
"""

import copy
import importlib
import importlib.util
import operator
import os
import re
import sys
import threading
from xml.etree.ElementTree import Element, SubElement


def _fmi_version():
    """3 if this copy is inside an FMI 3.0 FMU (its build stamp beside it says ``"fmi": 3``), else 2."""
    import json

    try:
        with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "comanip_build.json"), "rb") as fh:
            return int(json.loads(fh.read()).get("fmi", 2))
    except (OSError, ValueError, TypeError, AttributeError):
        return 2  # the source tree, or an FMU built before FMI 3.0 was known: FMI 2.0


FMI_VERSION = _fmi_version()
FMI = f"fmi{FMI_VERSION}"  # the prefix of the FMI calls, for messages
if FMI_VERSION == 3:
    from pythonfmu3 import Boolean, DefaultExperiment, String
    from pythonfmu3 import Float64 as Real
    from pythonfmu3 import Fmi3Causality as Fmi2Causality
    from pythonfmu3 import Fmi3Initial as Fmi2Initial
    from pythonfmu3 import Fmi3Slave as Fmi2Slave
    from pythonfmu3 import Fmi3Variability as Fmi2Variability
    from pythonfmu3 import Int32 as Integer
    from pythonfmu3.enums import Fmi3Status as Fmi2Status
    from pythonfmu3.fmi3slave import Fmi3StepResult

    REAL, INTEGER = "Float64", "Int32"  # the FMI type names, for messages and the modelDescription
else:
    from pythonfmu import (
        Boolean,
        DefaultExperiment,
        Fmi2Causality,
        Fmi2Initial,
        Fmi2Slave,
        Fmi2Variability,
        Integer,
        Real,
        String,
    )
    from pythonfmu.enums import Fmi2Status

    REAL, INTEGER = "Real", "Integer"

__all__ = ["ComanipSlave", "StepClock", "MAX_STEPS_PER_CALL", "PRIVATE", "load_private", "load_module", "once",
           "model_class", "forget_module", "forget_resources_path", "declare", "add_unit_definitions",
           "declare_dependencies", "RealWithUnit", "IntegerWithRange", "BASE_UNITS",
           "STEP_RTOL", "TIME_RTOL", "fast_get_real", "fast_set_real", "setting_refusal", "late_refusal",
           "INSTANTIATED", "INITIALISING", "STEPPING", "TERMINATED"]

# SI base-unit exponents of every unit the comanip FMUs use.
BASE_UNITS = {
    "1": {},
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.s2/m": {"kg": 1},
    "N.s3/m": {"kg": 1, "s": 1},
    "N.s4/m": {"kg": 1, "s": 2},
    "N.s5/m": {"kg": 1, "s": 3},
}


def _set_range(element, bounds, convert):
    low, high = bounds or (None, None)
    if low is not None:
        element.set("min", repr(convert(low)))
    if high is not None:
        element.set("max", repr(convert(high)))


class RealWithUnit(Real):
    """A pythonfmu Real that writes its ``unit`` (and its [min, max], if known) into the modelDescription."""

    def __init__(self, name, unit, bounds=None, **kwargs):
        super().__init__(name, **kwargs)
        if unit not in BASE_UNITS:
            raise ValueError(f"unit {unit!r} of {name} is not in BASE_UNITS")
        self.unit = unit
        self.bounds = bounds

    def to_xml(self):
        node = super().to_xml()
        real = node.find("Real") if FMI_VERSION == 2 else node  # FMI 3.0: <Float64 .../> itself
        real.set("unit", self.unit)
        if self.start is not None:  # pythonfmu writes 16 digits, which is not always the same double
            real.set("start", repr(float(self.start)))
        _set_range(real, self.bounds, float)
        return node


class IntegerWithRange(Integer):
    """A pythonfmu Integer that writes its [min, max], if known, into the modelDescription."""

    def __init__(self, name, bounds=None, **kwargs):
        super().__init__(name, **kwargs)
        self.bounds = bounds

    def to_xml(self):
        node = super().to_xml()
        _set_range(node.find("Integer") if FMI_VERSION == 2 else node, self.bounds, int)
        return node


_INF = float("inf")  # a communication step of more fixed steps than this is refused


class StepClock:
    """The rule every comanip FMU applies to fmi2DoStep's (t, step); ``check`` -> (n, None) or (0, refusal).

    Fixed step (``h`` given): t must be the next communication point t_start + k h (k = where
    the last step ended) within TIME_RTOL h: no jump, no going back; the step must be a whole
    number n >= 1 of h within STEP_RTOL (n = 1 for a host at the FMU's rate; tools such as
    ``fmpy simulate`` pick longer output intervals), or end at a later communication point
    t_start + (k + n) h within TIME_RTOL h (a host that adds up h and clips its last step at its
    stop time), or end within TIME_RTOL h of where it starts, t_start + k h: n = 0, a sliver that
    does nothing (the FMU stays at t_k, its outputs unchanged).  Any other step is refused.
    Variable step (``h`` None): the step must be finite and > 0, n = 1, and t must be where the
    last step ended (within TIME_RTOL of that step).
    """

    def __init__(self, t_start, h=None):
        self.t_start = t_start
        self.h = h
        self.k = 0  # the next step's index (fixed step)
        self.t_next = t_start  # where the next step must start (variable step)
        self.last_step = None

    def check(self, t, step):
        h = self.h
        if h is not None and step == h and t == self.t_start + self.k * h:
            return 1, None  # the common case, exactly on the grid (our master, fmpy's first 0.5 s)
        if not (isinstance(step, float) and 0.0 < step < float("inf")):
            return 0, f"communication step {step!r} s at t = {t!r} s: must be finite and > 0"
        if h is None:
            tol = TIME_RTOL * (self.last_step if self.last_step is not None else step)
            if not abs(t - self.t_next) <= tol:
                return 0, (f"communication point t = {t!r} s is not where the last step ended ({self.t_next!r} s): "
                           "time must run on without gaps or going back")
            return 1, None
        if not step / h < MAX_STEPS_PER_CALL + 0.5:
            return 0, (f"communication step {step!r} s at t = {t!r} s is more than {MAX_STEPS_PER_CALL} of the "
                       f"FMU's fixed steps h = {h!r} s")
        want = self.t_start + self.k * h
        if not abs(t - want) <= TIME_RTOL * h:
            return 0, (f"communication point t = {t!r} s is not the next one, t_start + k h = {want!r} s "
                       f"(k = {self.k}; steps must follow each other)")
        n = time_grid.steps_in(step, h)
        if n is not None:
            return n, None
        n = int(round((t + step - self.t_start) / h)) - self.k  # the communication point the step ends at
        if n >= 0 and abs(t + step - (self.t_start + (self.k + n) * h)) <= TIME_RTOL * h:
            return n, None
        return 0, (f"communication step {step!r} s at t = {t!r} s is not a whole multiple of the FMU's "
                   f"fixed step h = {h!r} s (within {STEP_RTOL:g} h), nor does it end at a communication point "
                   f"t_start + k h (within {TIME_RTOL:g} h)")

    def on_grid(self, t, step):
        """True for the common step, accepted without further checks: exactly h at exactly t_start + k h
        (fixed step), or a positive step from where the last one ended (variable step).  (ComanipSlave._fast_step
        has the same test inline.)"""
        h = self.h
        if h is not None:
            return step == h and t == self.t_start + self.k * h
        return 0.0 < step < _INF and abs(t - self.t_next) <= TIME_RTOL * step

    def advance(self, t, step, n):
        """Record a completed step of ``n`` fixed steps (1 for a variable-step FMU)."""
        self.k += n
        self.t_next = t + step
        self.last_step = step  # (ComanipSlave._fast_step does the same for n = 1, inline)


def add_unit_definitions(root, slave):
    """Insert the UnitDefinitions element for the units ``slave`` uses (before LogCategories)."""
    used = sorted({v.unit for v in slave.vars.values() if isinstance(v, RealWithUnit)})
    defs = Element("UnitDefinitions")
    for unit in used:
        u = SubElement(defs, "Unit", {"name": unit})
        if BASE_UNITS[unit]:
            SubElement(u, "BaseUnit", {k: str(e) for k, e in BASE_UNITS[unit].items()})
    children = list(root)
    at = next((i for i, c in enumerate(children) if c.tag not in ("CoSimulation", "ModelExchange")), len(children))
    root.insert(at, defs)
    return root


def declare_dependencies(root, slave):
    """Give every output's ``<Unknown>`` in ModelStructure/Outputs its ``dependencies`` (``slave.DEPENDENCIES``).

    FMI 2.0 (section 2.2.8): an Unknown without the attribute depends on *all* inputs, an empty list on none.
    For co-simulation that is what an output read after setting inputs depends on, before the next
    fmi2DoStep; pythonfmu writes no attribute, so a host such as OMSimulator sees every output fed through
    by every input (an algebraic loop it solves at every step).  ``DEPENDENCIES`` names, per output, the
    inputs it depends on within a step (default: none); the attribute lists their 1-based indices in
    ModelVariables, and ``dependenciesKind`` says "dependent" for each.
    """
    if FMI_VERSION == 3:
        # FMI 3.0 (section 2.4.8): <Output valueReference=...> elements, dependencies as value references
        ref_of = {v.name: v.value_reference for v in slave.vars.values()}
        unknowns, key = root.findall("ModelStructure/Output"), "valueReference"
    else:
        ref_of = {v.name: i + 1 for i, v in enumerate(slave.vars.values())}
        outputs = root.find("ModelStructure/Outputs")
        unknowns, key = (outputs if outputs is not None else ()), "index"
    name_of = {ref: name for name, ref in ref_of.items()}
    for unknown in unknowns:
        on = slave.DEPENDENCIES.get(name_of[int(unknown.get(key))], ())
        unknown.set("dependencies", " ".join(str(ref_of[name]) for name in on))
        if on:
            unknown.set("dependenciesKind", " ".join("dependent" for _ in on))
    return root


def fixed_internal_step(root, h):
    """FMI 3.0: write ``fixedInternalStepSize`` = ``h`` [s] on CoSimulation (the step the FMU computes with)."""
    if FMI_VERSION == 3 and h is not None:
        root.find("CoSimulation").set("fixedInternalStepSize", repr(float(h)))
    return root


PRIVATE = "comanip_private"  # the folder beside the slave script that holds the FMU's own packages


def load_module(name, path):
    """The module in file ``path``, executed under ``name`` and not entered in sys.modules."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _plant_module(name):
    """The FMU's own copy of the stdlib-only module comanip.plant.<name>, or the installed one (a checkout)."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), PRIVATE, "comanip", "plant", f"{name}.py")
    if os.path.exists(path):
        return load_module(f"{__name__}_{name}", path)
    return importlib.import_module(f"comanip.plant.{name}")


faults = _plant_module("faults")  # the log category of each kind of fault
time_grid = _plant_module("time_grid")  # the tolerances of the time grid
STEP_RTOL, TIME_RTOL, MAX_STEPS_PER_CALL = time_grid.STEP_RTOL, time_grid.TIME_RTOL, time_grid.MAX_STEPS_PER_CALL


def fault_of_exception(exc):
    """The kind of fault an exception of the models reports (its ``fault``; else 'failed')."""
    fault = getattr(exc, "fault", None)
    return fault if fault in faults.FAULTS else faults.FAULT_FAILED


# The pythonfmu and pythonfmu3 versions (inclusive ranges) whose internals the workarounds here and in the C shim
# (fmus/native/*.c) were made for and checked against; pyproject.toml pins the same ranges, tests/test_pins.py
# holds the two equal and names, for another version, what to re-check (WORKAROUNDS).
WORKAROUND_VERSIONS = {"pythonfmu": ((0, 6, 5), (0, 7, 0)), "pythonfmu3": ((0, 3, 4), (0, 3, 4))}
WORKAROUNDS = {
    "pythonfmu": (
        "findClass's Py_DECREF of the borrowed module dict (PySlaveInstance.cpp; _give_back_findclass_reference)",
        "fmi2Instantiate running the slave script twice (model_class, load_private)",
        "the wrapper freeing its PyState at exit, then writing into it (fmus/native/process_exit.c)",
        "fmi2Instantiate's resource location to path (fmus/native/resource_location.c)",
        "the state checks of the calls (fmus/native/state_machine.c) and the status queries (truthful_status.c)",
    ),
    "pythonfmu3": (
        "fmi3EnterInitializationMode dropping the start time (fmus/native/fmi3_shim.c)",
        "value references handed on signed (_vr), fmi3Get/Set of an unknown reference (fmi3Fatal)",
        "a failed doStep as a bare False (_STEP_FAILED), no Scheduled Execution",
    ),
}

FINDCLASS_OVERRELEASES = ((0, 6, 4), (0, 7, 0))  # the pythonfmu versions whose findClass releases a reference too many

_ONCE = {}  # what all instances of this FMU copy share (this module is loaded once per FMU copy and process)


def once(key, make):
    """``make()`` the first time ``key`` is asked for in this process and FMU copy, then the same object."""
    try:
        return _ONCE[key]
    except KeyError:
        return _ONCE.setdefault(key, make())


def _give_back_findclass_reference():
    """``Py_IncRef`` if this FMU's pythonfmu wrapper over-releases the script's globals, else None.

    findClass (PySlaveInstance.cpp, pythonfmu 0.6.4 to 0.7.0, the versions comanip builds with) ends
    with ``Py_DECREF(pGlobals)`` of the module dict that ``PyModule_GetDict`` only lent it: one
    reference too few at every fmi2Instantiate.  The FMU's resources hold the pythonfmu its wrapper
    was built from (``pythonfmu/_version.py``); for another version, or without ctypes, None.
    """
    try:
        with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "pythonfmu", "_version.py")) as fh:
            found = re.search(r"""__version__\s*=\s*["'](\d+)\.(\d+)\.(\d+)""", fh.read())
        low, high = FINDCLASS_OVERRELEASES
        if found is None or not low <= tuple(int(g) for g in found.groups()) <= high:
            return None
        import ctypes

        incref = ctypes.pythonapi.Py_IncRef
        incref.argtypes, incref.restype = [ctypes.py_object], None
        return incref
    except (OSError, ImportError, AttributeError):
        return None


_GIVE_BACK = _give_back_findclass_reference()


def model_class(cls, namespace, local_namespace):
    """The model class every instance of this FMU copy shares: the first ``cls`` of its name.

    Each slave script ends with ``Name = support.model_class(Name, globals(), locals())``.
    pythonfmu's fmi2Instantiate defines the class twice (the script's import, then findClass's
    second run with the module's dict as globals and a dict of its own as locals) and keeps a
    list of the MRO of every class of the second run for good, hence the class, its methods
    and their globals: everything the script reached.  Bound to one shared class in both
    namespaces, the fresh classes are garbage instead.

    The leaked classes also kept the module dict alive that findClass releases once too often
    (``_give_back_findclass_reference``); with them gone that reference is given back here, in
    the second run (``namespace is not local_namespace``), once per fmi2Instantiate.  Without a
    known wrapper ``cls`` is returned unchanged (a class per instance, as pythonfmu does).
    """
    if _GIVE_BACK is None:
        return cls
    if namespace is not local_namespace:
        _GIVE_BACK(namespace)
    return once(("model class", cls.__qualname__), lambda: cls)


def load_private(script, *names):
    """The FMU's own copies of ``names`` (a tuple of modules, in order), loaded once per FMU copy and process.

    ``script``: the slave script's ``__file__``; see ``_load_private``.
    """
    return once(("load_private", os.path.basename(script), names), lambda: _load_private(script, names))


def _load_private(script, names):
    """The FMU's own copies of ``names`` (a tuple of modules, in order); ``script``: the slave script's ``__file__``.

    A name is a module of ``comanip`` by its dotted name below it (``"plant"``,
    ``"hil_link.comanip_v1"``), imported as a package module, or a single module
    by its path (``"controller/interface.py"``, loaded by ``load_module`` under a
    name of this FMU's own).  They are read from ``comanip_private/comanip/``
    beside the script; the script run from the source tree has none: modules are
    then imported from the installed ``comanip`` and single files read from it.
    """
    here = os.path.dirname(os.path.abspath(script))
    private = os.path.join(here, PRIVATE)
    tag = os.path.splitext(os.path.basename(script))[0]
    modules = _import_private(private, [n for n in names if not n.endswith(".py")])
    out = []
    for name in names:
        if name in modules:
            out.append(modules[name])
            continue
        path = os.path.join(private, "comanip", name)
        if not os.path.exists(path):
            package, _, module = name.partition("/")
            path = os.path.join(os.path.dirname(importlib.import_module(f"comanip.{package}").__file__), module)
        out.append(load_module(f"{tag}_{name[:-3].replace('/', '_')}", path))
    return tuple(out)


def _import_private(resources, names):
    """{name: module} of the modules ``comanip.<name>`` from ``resources`` (or the installed comanip if absent there).

    The FMU's copy of ``comanip`` is imported under a name of its own, ``_comanip_private_<hash>`` of
    its folder and its build stamp (``comanip_build.json``): the FMU-side packages import each other
    relatively (``from ..plant import ...``), so they work under any name, and the host's own
    ``comanip`` (comanip's master, a sweep worker whose other threads import from it meanwhile) is
    never touched.  The copy is imported once per process and FMU copy; every instance of that
    FMU uses it (module code is stateless: the models' state lives in the instances).
    """
    if not names:
        return {}
    root = os.path.join(resources, "comanip")
    if not all(os.path.isdir(os.path.join(root, n.split(".")[0])) for n in names):  # run from the source tree
        return {n: importlib.import_module(f"comanip.{n}") for n in names}
    top = _private_package(resources, root)
    return {n: importlib.import_module(f"{top}.{n}") for n in names}


def _private_package(resources, root):
    """The name in sys.modules of this FMU copy's private ``comanip`` package (imported if not yet)."""
    import hashlib

    stamp = os.path.join(os.path.dirname(resources), "comanip_build.json")
    try:
        with open(stamp, "rb") as fh:
            built = fh.read()
    except OSError:
        built = b""
    key = os.path.realpath(resources).encode("utf-8", "surrogateescape") + b"\0" + built
    name = f"_comanip_private_{hashlib.sha256(key).hexdigest()[:16]}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, os.path.join(root, "__init__.py"),
                                                      submodule_search_locations=[root])
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    return name


def forget_resources_path(resources):
    """Take the resources folder off the front of sys.path, where pythonfmu's fmi2Instantiate put it.

    The wrapper inserts it at ``sys.path[0]`` at every fmi2Instantiate, before it imports the
    script, and never removes it: 1,000 instances leave 1,000 entries, which every later import
    in the process walks, and the FMU's files (its copy of pythonfmu among them) shadow the
    host's.  Once the script is imported nothing needs it there.
    """
    if resources and sys.path and sys.path[0] == resources:
        del sys.path[0]


def forget_module(name):
    """Drop the slave script's module from sys.modules once it is instantiated.

    pythonfmu imports the script by name in the shared interpreter; a cached
    module from an earlier, since-deleted extraction folder makes the next
    fmi2Instantiate of that FMU crash (seen with pythonfmu 0.7.0 under fmpy's
    simulate_fmu, which deletes its folder).  Without the cache each instance
    imports the script, and the code, from its own resources.
    """
    sys.modules.pop(name, None)


def _tuple_getter(names):
    """A function of an object: the tuple of its attributes ``names`` (also for one or none)."""
    names = tuple(names)
    if len(names) > 1:
        return operator.attrgetter(*names)
    if names:
        name = names[0]
        return lambda obj: (getattr(obj, name),)
    return lambda obj: ()


SHIM_REGISTRY = "_comanip_fmi_shim_registry"  # a module of the process: {thread id: the slave just created}


def register_for_shim(slave):
    """Leave ``slave`` where comanip's FMI shim finds it right after pythonfmu's fmi2Instantiate returns.

    The shim calls fmi2Instantiate of pythonfmu's wrapper and then, in the same thread, takes the
    slave created by that call from this registry (by thread id: instances created in other
    threads at the same time do not mix).  All FMUs in a process share one interpreter, so the
    registry is one module in sys.modules, whatever copy of this file each FMU loaded.
    """
    registry = _shim_registry()
    registry.slaves[threading.get_ident()] = slave


def _shim_registry():
    registry = sys.modules.get(SHIM_REGISTRY)
    if registry is None:
        registry = sys.modules.setdefault(SHIM_REGISTRY, type(sys)(SHIM_REGISTRY))
        registry.slaves = {}
    if not hasattr(registry, "start_times"):  # (a registry made by a copy of this module from before FMI 3.0)
        registry.start_times = {}
    return registry


def take_start_time():
    """FMI 3.0: the start time [s] comanip's FMI 3.0 shim (fmus/native/fmi3_shim.c) left for this thread's
    fmi3EnterInitializationMode (pythonfmu3 drops it), or None without the shim (then t_start stays 0)."""
    return _shim_registry().start_times.pop(threading.get_ident(), None)


_CAUSALITY = {
    "parameter": Fmi2Causality.parameter,
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
}
_VARIABILITY = {
    "fixed": Fmi2Variability.fixed,
    "tunable": Fmi2Variability.tunable,
    "continuous": Fmi2Variability.continuous,
    "discrete": Fmi2Variability.discrete,
}


def declare(slave, name, causality, variability, unit, description, integer=False, setter=None, bounds=None):
    """Register attribute ``name`` of ``slave`` as an FMI variable with ``unit`` and optional [min, max] ``bounds``.

    Outputs are declared initial="exact" (their value after initialisation is
    their start value), which pythonfmu needs for a clean ``fmpy validate``.
    ``setter``: a custom setter (e.g. one that marks a tunable parameter changed).
    """
    kwargs = {"causality": _CAUSALITY[causality], "variability": _VARIABILITY[variability], "description": description}
    if causality == "output":
        kwargs["initial"] = Fmi2Initial.exact
    if setter is not None:
        kwargs["setter"] = setter
    if integer:  # FMI 2.0 has no unit on Integer: the description says it is a count/flag
        slave.register_variable(IntegerWithRange(name, bounds, **kwargs))
    else:
        slave.register_variable(RealWithUnit(name, unit, bounds, **kwargs))


# pythonfmu's get_real/set_real look each variable up and type-check it on every
# call (~0.3 us per variable).  These drop-ins resolve each distinct list of value
# references once and then read or write all of it in one C-level call; called
# 100,000 times per simulated 10 s, that difference decides real time.


def _plan(slave, vrs, for_set):
    cache = slave.__dict__.setdefault("_fast_real_plans", {})
    key = (for_set, tuple(vrs))
    plan = cache.get(key)
    if plan is None:
        plan = _set_plan(slave, vrs) if for_set else _get_plan(slave, vrs)
        cache[key] = plan
    # remember the last list: a master asks for the same one every step
    slave.__dict__["_fast_real_set" if for_set else "_fast_real_get"] = (list(vrs), plan)
    return plan


def _get_plan(slave, vrs):
    names = []
    for vr in vrs:
        var = slave.vars.get(vr)
        if not isinstance(var, Real):  # refused (fmi2Error / fmi3Error through the shim), every time it is asked
            message = f"{FMI}Get{REAL}: {get_refusal(var, vr, REAL)}; nothing was read"
            zeros = (0.0,) * len(vrs)
            return lambda s: (s.error(message), zeros)[1]
        names.append(var.name)
    getter = operator.attrgetter(*names)
    return getter if len(names) > 1 else (lambda s: (getter(s),))


def _set_plan(slave, vrs):
    """(names, slow) for fmi2SetReal of ``vrs``; ``slow`` is None for inputs only (one dict update).

    Otherwise ``slow`` = (setters by position, names of fixed parameters, refusal or None):
    what must go through setters, what may be set only before the end of initialisation
    (decided per call, as the FMU's state changes), and why the whole call is refused
    (a variable that is no settable Real: an output, another type, no variable).  Decided
    once per list of value references: the per-call cost of the inputs' list is unchanged.
    """
    names, setters, fixed, refusal = [], {}, [], None
    for vr in vrs:
        var = slave.vars.get(vr)
        problem = setting_refusal(var, vr, Real, REAL)
        if problem is not None:
            refusal = refusal or problem
            names.append(None)
            continue
        names.append(var.name)
        if var.variability != Fmi2Variability.continuous:
            setters[len(names) - 1] = var.setter  # parameters may have their own setters
            if var.variability == Fmi2Variability.fixed:
                fixed.append(var.name)
    if not setters and refusal is None:
        return tuple(names), None
    return tuple(names), (setters, tuple(fixed), refusal)


def get_refusal(var, vr, type_name):
    """Why ``vr`` (its variable ``var``, or None) cannot be read as a ``type_name``: the message's middle part."""
    if var is None:
        return f"no variable has valueReference {shown_vr(vr)}"
    return f"valueReference {shown_vr(vr)} ({var.name}) is not a {type_name}"


def shown_vr(vr):
    """A value reference as the host gave it: an unsigned 32-bit number (pythonfmu3 hands it on signed)."""
    return vr % 2**32 if isinstance(vr, int) else vr


def setting_refusal(var, vr, cls, type_name):
    """Why a host may never set ``var`` (value reference ``vr``) through fmi2Set<type_name>, or None.

    Only inputs and parameters can be set (FMI 2.0's causality rules): never an output.
    Whether a fixed parameter may be set depends on the FMU's state: ``late_refusal``.
    """
    if var is None:
        return f"{FMI}Set{type_name}: no variable has valueReference {shown_vr(vr)}; nothing was set"
    if not isinstance(var, cls) or var.setter is None:
        return f"{FMI}Set{type_name}: {var.name} (valueReference {vr}) is not a settable {type_name}; nothing was set"
    if var.causality not in (Fmi2Causality.input, Fmi2Causality.parameter):
        return (f"{FMI}Set{type_name}: {var.name} has causality {var.causality.name}: a host can set only inputs "
                f"and parameters; nothing was set")
    return None


def late_refusal(slave, name, type_name):
    """The refusal of setting the fixed parameter ``name`` once initialisation has ended, or None before."""
    if slave.fmi_phase not in (STEPPING, TERMINATED):
        return None
    return (f"{FMI}Set{type_name}: {name} is a fixed parameter: it can be set only before "
            f"{FMI}ExitInitializationMode (FMI {FMI_VERSION}.0), and keeps its value {getattr(slave, name)!r}; "
            "nothing was set")


def _set_slow(slave, names, slow, values):
    setters, fixed, refusal = slow
    if refusal is None and fixed:
        refusal = late_refusal(slave, fixed[0], REAL)
    if refusal is not None:
        slave.error(refusal)
        return
    for i, (name, value) in enumerate(zip(names, values)):
        setter = setters.get(i)
        if setter is not None:
            setter(value)
        else:
            slave.__dict__[name] = value


def fast_get_real(slave, vrs):
    """Drop-in for Fmi2Slave.get_real."""
    if not vrs:
        return []
    last = slave.__dict__.get("_fast_real_get")
    getter = last[1] if last is not None and last[0] == vrs else _plan(slave, vrs, False)
    return list(getter(slave))


def fast_set_real(slave, vrs, values):
    """Drop-in for Fmi2Slave.set_real: inputs in one dict update, parameters through their setters.

    Refused as a whole (fmi2Error, a message, nothing set): an output or any variable that
    is no settable Real, and a fixed parameter after initialisation (``_set_plan``).
    """
    if not vrs:
        return
    last = slave.__dict__.get("_fast_real_set")
    names, slow = last[1] if last is not None and last[0] == vrs else _plan(slave, vrs, True)
    if slow is None:
        slave.__dict__.update(zip(names, values))
        return
    _set_slow(slave, names, slow, values)


_STATE = "state" if FMI_VERSION == 2 else "State"  # fmi2SetFMUstate, fmi3SetFMUState

# The FMU's state as far as the setters and doStep care (FMI 2.0 co-simulation state machine).
INSTANTIATED, INITIALISING, STEPPING, TERMINATED = "instantiated", "initialisation mode", "stepping", "terminated"


class ComanipSlave(Fmi2Slave):
    """What the comanip slaves share: their variables from tables, units, errors, state, fast get/set.

    A slave script binds this class to the name ``Fmi2Slave`` and derives its model
    class from it: pythonfmu finds the model class by the text
    ``class <Name>(Fmi2Slave):``.  Subclasses set the tables and write
    ``initialise()`` (build ``self.core`` from the parameters; raise one of
    ``INIT_ERRORS`` for a bad value) and ``step(t, h)`` (return False after
    logging an error) or ``step_outputs(t, h)`` (return the outputs in
    ``OUTPUTS``' order, which the shim's direct path hands over as they are, or
    None after logging an error).  Errors are logged with status fmi2Error, which comanip's
    FMI shim turns into the call's return status, under the log category of their
    kind of fault (``error``; comanip.plant.faults), declared in LogCategories.

    What FMI 2.0 forbids a host is refused that way too, and changes nothing: setting an
    output, a variable of another type or none, a fixed parameter after
    fmi2ExitInitializationMode (``fast_set_real``, ``set_integer``/``set_boolean``/
    ``set_string``); fmi2DoStep before initialisation or after fmi2Terminate (``do_step``;
    a subclass's own ``terminate`` is wrapped so that this holds for it too).
    """

    author = "comanip"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=time_grid.MACRO_STEP)
    log_categories = {**Fmi2Slave.log_categories,
                      **{faults.log_category(f): text for f, text in faults.DESCRIPTIONS.items()}}
    PARAMETERS = {}  # name -> (default, unit, description)
    RANGES = {}  # name -> (min, max) of the parameters whose range is known (None: unbounded)
    TUNABLE = ()  # parameters that may change during a run
    INPUTS = {}  # name -> (unit, description)
    INPUT_STARTS = {}  # name -> start value (default 0)
    OUTPUTS = {}
    OUTPUT_VARIABILITY = "discrete"
    # output -> the inputs it depends on within a step (declare_dependencies); none for comanip's FMUs: every
    # output is computed in fmi2DoStep from the inputs set before it and only read afterwards
    DEPENDENCIES = {}
    INIT_ERRORS = ()

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        forget_module(type(self).__module__)
        if "logger" in kwargs:  # made by pythonfmu's wrapper (its builder takes its sys.path entry off itself)
            forget_resources_path(self.resources)
        for name, (default, unit, text) in self.PARAMETERS.items():
            setattr(self, name, default)
            tunable = name in self.TUNABLE
            declare(self, name, "parameter", "tunable" if tunable else "fixed", unit, text,
                    integer=isinstance(default, int), setter=self._tunable_setter(name) if tunable else None,
                    bounds=self.RANGES.get(name))
        for name, (unit, text) in self.INPUTS.items():
            setattr(self, name, float(self.INPUT_STARTS.get(name, 0.0)))
            declare(self, name, "input", "continuous", unit, text)
        self._input_values = _tuple_getter(self.INPUTS)  # the inputs' values now, in INPUTS' order (for step)
        for name, (unit, text) in self.OUTPUTS.items():
            setattr(self, name, 0.0)
            declare(self, name, "output", self.OUTPUT_VARIABILITY, unit, text)
        self.t_start = 0.0
        self.core = None
        self.clock = None  # StepClock, from the end of initialisation
        self.multi_step_noted = False
        self.failed = None  # why a step failed: the FMU then stays failed (fmi2Error) and its outputs are NaN
        self.init_error = None
        self.changed = False  # a tunable parameter was set since the last step
        self._fast = None  # the shim's direct path (fmi_fast_path)
        if FMI_VERSION == 3:  # FMI 3.0 wants its independent variable declared: last, so the others keep their vrs
            time = RealWithUnit("time", "s", causality=Fmi2Causality.independent,
                                variability=Fmi2Variability.continuous,
                                description="simulation time: the communication point the FMU is at")
            self.register_variable(time)
            time.setter = None  # read-only (the clock's), also for pythonfmu3's fmi3SetFMUState
        register_for_shim(self)
        self.fmi_phase = INSTANTIATED

    def current_time(self):
        """The communication point [s] the FMU is at: where its last step ended, t_start before the first."""
        clock = self.clock
        return self.t_start if clock is None else clock.t_next

    get_real = fast_get_real
    set_real = fast_set_real

    # ------------------------------------------------------------------ the shim's direct path
    # comanip's FMI shim (fmus/native/direct_path.c) serves fmi2SetReal of the inputs and
    # fmi2GetReal of the outputs from arrays of its own, and calls ``_fast_step`` for fmi2DoStep:
    # one Python call per macro step instead of three through pythonfmu's wrapper.  On that path
    # the inputs come as arguments and the outputs go back as the step's tuple; the attributes of
    # both follow only when a call that pythonfmu serves needs them (``_fast_flush`` before it,
    # which the shim makes whenever they lag), and ``_fast_refresh`` reloads the arrays after it.

    def fmi_fast_path(self):
        """What the shim needs: (input value references, output value references, step, messages, flush,
        refresh, log queue) for the Real inputs and outputs."""
        ins = [vr for vr, v in self.vars.items() if isinstance(v, Real) and v.causality == Fmi2Causality.input]
        outs = [vr for vr, v in self.vars.items() if isinstance(v, Real) and v.causality == Fmi2Causality.output]
        in_names = tuple(self.vars[vr].name for vr in ins)
        out_names = tuple(self.vars[vr].name for vr in outs)
        # a subclass that writes step_outputs takes the inputs and returns the outputs in INPUTS' and OUTPUTS'
        # order: the shim's, if all are Real
        own = (type(self).step_outputs is not ComanipSlave.step_outputs and in_names == tuple(self.INPUTS)
               and out_names == tuple(self.OUTPUTS))
        self._fast = (in_names, _tuple_getter(in_names), _tuple_getter(out_names), own)
        self._fast_out = None  # the outputs of the direct steps since the last flush, not yet attributes
        return (tuple(ins), tuple(outs), self._fast_step, self._fast_messages, self._fast_flush, self._fast_refresh,
                self.log_queue)

    def _fast_step(self, current_time, step_size, *inputs):
        """fmi2DoStep with these input values [their units]: the outputs' values, or None if the step failed."""
        fast = self._fast
        clock = self.clock
        if fast[3] and clock is not None and self.failed is None:
            h = clock.h
            if (step_size == h and current_time == clock.t_start + clock.k * h) if h is not None else \
                    (0.0 < step_size < _INF and abs(current_time - clock.t_next) <= TIME_RTOL * step_size):
                # do_step's hot path, inline: a step on the clock's grid (StepClock.on_grid, inline)
                out = self.step_outputs(current_time, step_size, *inputs)
                if out is not None:
                    clock.k += 1  # clock.advance(current_time, step_size, 1), inline
                    clock.t_next = current_time + step_size
                    clock.last_step = step_size
                    self._fast_out = out  # the attributes follow at the next flush
                    return out
                self._fast_flush(*inputs)
                self.fail(f"the step at t = {current_time!r} s failed")
                return None
        self._fast_flush(*inputs)  # any other step reads and writes the attributes
        return fast[2](self) if self.do_step(current_time, step_size) else None

    def _fast_messages(self):
        """The log messages since the last call as (status, category, text), for the host's logger."""
        queue = self.log_queue
        out = [(int(m.status), m.category or "", str(m.msg)) for m in queue]
        del queue[:]
        return out

    def _fast_flush(self, *inputs):
        """The attributes brought up to date: the inputs set through the shim, the outputs of its direct steps."""
        attributes = self.__dict__
        attributes.update(zip(self._fast[0], inputs))
        out = self._fast_out
        if out is not None:
            self._fast_out = None
            attributes.update(zip(self.OUTPUTS, out))

    def _fast_refresh(self):
        """(inputs, outputs) now (after a call that pythonfmu served)."""
        return self._fast[1](self), self._fast[2](self)
    # ------------------------------------------------------------------ the FMI 2.0 rules for a careless host
    # Refusals log an error (the call returns fmi2Error through comanip's shim) and change nothing;
    # they never raise (pythonfmu turns an exception into fmi2Fatal).

    def __init_subclass__(cls, **kwargs):
        """A subclass's own ``terminate`` (the bridge's) is wrapped so that the FMU knows it has terminated."""
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get("terminate")
        if own is not None and not getattr(own, "_comanip_terminate", False):
            def terminate(self, _own=own):
                try:
                    return _own(self)
                finally:
                    self._mark_terminated()

            terminate.__doc__ = own.__doc__
            terminate._comanip_terminate = True
            cls.terminate = terminate

    def _mark_terminated(self):
        self.fmi_phase = TERMINATED
        self.clock = None  # doStep now refuses (do_step's clock test: no cost per step)

    def enter_initialization_mode(self):
        self.fmi_phase = INITIALISING
        if FMI_VERSION == 3:  # FMI 3.0 has no fmi3SetupExperiment: the start time comes with this call
            start = take_start_time()
            if start is not None:
                self.t_start = start

    def terminate(self):
        self._mark_terminated()

    terminate._comanip_terminate = True

    def _checked_set(self, vrs, values, cls, type_name):
        """fmi2Set<type_name> of ``vrs``: all of them through their setters, or none (a refusal logged)."""
        variables = [self.vars.get(vr) for vr in vrs]
        for vr, var in zip(vrs, variables):
            refusal = setting_refusal(var, vr, cls, type_name)
            if refusal is None and var.causality == Fmi2Causality.parameter and \
                    var.variability == Fmi2Variability.fixed:
                refusal = late_refusal(self, var.name, type_name)
            if refusal is not None:
                self.error(refusal)
                return
        for var, value in zip(variables, values):
            var.setter(value)

    def set_integer(self, vrs, values):
        self._checked_set(vrs, values, Integer, INTEGER)

    def set_boolean(self, vrs, values):
        self._checked_set(vrs, values, Boolean, "Boolean")

    def set_string(self, vrs, values):
        self._checked_set(vrs, values, String, "String")

    def to_xml(self, model_options=None):
        root = declare_dependencies(add_unit_definitions(super().to_xml(model_options or {}), self), self)
        return fixed_internal_step(root, self.declared_fixed_step())

    def declared_fixed_step(self):
        """The step h [s] the FMU computes with by default (FMI 3.0's fixedInternalStepSize), or None."""
        return None

    def _tunable_setter(self, name):
        def set_value(value):
            setattr(self, name, value)
            self.changed = True

        return set_value

    def parameter_values(self):
        return {name: getattr(self, name) for name in self.PARAMETERS}

    def _changed_parameters(self):
        """'T = 1e+308, ...': the parameters whose values differ from their defaults."""
        return ", ".join(f"{name} = {value!r}" for name, value in self.parameter_values().items()
                         if value != self.PARAMETERS[name][0])

    def error(self, message, fault=faults.FAULT_CALL):
        """Log ``message`` as an error of this instance (the call returns fmi2Error), under the log category of
        ``fault`` (comanip.plant.faults; default: a call refused)."""
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error, faults.log_category(fault))

    def init_fault(self, exc):
        """The kind of fault an exception of ``INIT_ERRORS`` reports (comanip.plant.faults)."""
        return fault_of_exception(exc)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.t_start = start_time

    def exit_initialization_mode(self):
        self.fmi_phase = STEPPING  # from here on, fixed parameters keep their values
        try:
            self.initialise()
        except self.INIT_ERRORS as exc:
            self.init_error = str(exc)
            self.error(self.init_error, self.init_fault(exc))
        except Exception as exc:  # noqa: BLE001 -- raised, pythonfmu makes it fmi2Fatal, naming nothing
            self.init_error = (f"initialisation failed ({type(exc).__name__}: {exc}) with the parameters set away "
                               f"from their defaults: {self._changed_parameters() or 'none'}")
            self.error(self.init_error, faults.FAULT_FAILED)
        else:
            self.init_error = None  # an earlier initialisation's failure (before an FMU state was set back) is over
            self.clock = StepClock(self.t_start, self.fixed_step())
        self.changed = False

    def do_step(self, current_time, step_size):
        clock = self.clock
        if clock is not None and self.failed is None and clock.on_grid(current_time, step_size):
            if self.step(current_time, step_size):  # the hot path: a step on the clock's grid
                clock.advance(current_time, step_size, 1)
                return True
            self.fail(f"the step at t = {current_time!r} s failed")
            return False
        if self.init_error is not None:
            self.error(f"not initialised: {self.init_error}")
            return False
        if self.failed is not None:
            self.error(f"failed earlier and cannot go on ({FMI}Reset, or {FMI}SetFMU{_STATE} to a state before): "
                       f"{self.failed}")
            return False
        clock = self.clock
        if clock is None:
            self.error(f"{FMI}DoStep after {FMI}Terminate ({FMI}Reset first, to run again)"
                       if self.fmi_phase == TERMINATED else
                       f"{FMI}DoStep before initialisation ({FMI}ExitInitializationMode)")
            return False
        n, refusal = clock.check(current_time, step_size)
        if refusal is not None:
            self.error(refusal, faults.FAULT_STEP)
            return False
        if n == 0:  # a sliver at the communication point (StepClock): nothing to do
            clock.advance(current_time, step_size, 0)
            return True
        if n == 1:
            ok = self.step(current_time, step_size)
        else:
            ok = self.steps(current_time, n)
        if ok:
            clock.advance(current_time, step_size, n)
        else:
            self.fail(f"the step at t = {current_time!r} s failed")
        return ok

    def fail(self, reason):
        """Enter the failed state: every later step is refused, and the outputs become NaN.

        A host that ignores fmi2Error (ecos 0.7.2 drops fmi2DoStep's status) then records NaN
        from the failure on instead of plausible numbers frozen at their last values.
        """
        self.failed = reason
        nan = float("nan")
        for name in self.OUTPUTS:
            setattr(self, name, nan)

    def steps(self, current_time, n):
        """A communication step of n > 1 fixed steps: n steps from current_time on the held inputs."""
        if not self.multi_step_noted:
            self.multi_step_noted = True
            self.log(f"{self.instance_name}: communication step of {n} x h = {n * self.clock.h!r} s: the FMU "
                     f"runs {n} steps of h = {self.clock.h!r} s on the inputs held over it; it is designed for "
                     f"a host stepping h (fmpy simulate: --output-interval {self.clock.h!r})", Fmi2Status.warning)
        h = self.clock.h
        for i in range(n):
            if not self.step(current_time + i * h, h):
                return False
        return True

    def fixed_step(self):
        """The FMU's fixed communication step h [s] after initialisation, or None (any step)."""
        return None

    def initialise(self):
        raise NotImplementedError

    def step(self, current_time, step_size):
        """One step from current_time [s] over step_size [s]: True, or False after logging an error.

        A subclass writes this or :meth:`step_outputs`."""
        out = self.step_outputs(current_time, step_size, *self._input_values(self))
        if out is None:
            return False
        self.__dict__.update(zip(self.OUTPUTS, out))
        return True

    def step_outputs(self, current_time, step_size, *inputs):
        """One step on the inputs' values in ``INPUTS``' order: the outputs after it in ``OUTPUTS``' order [their
        units], or None after logging an error."""
        raise NotImplementedError

    def _get_fmu_state(self):
        return {"vars": super()._get_fmu_state(), "core": copy.deepcopy(self.core), "t_start": self.t_start,
                "clock": copy.deepcopy(self.clock), "failed": self.failed}

    def _set_fmu_state(self, state):
        super()._set_fmu_state(state["vars"])
        self.core = copy.deepcopy(state["core"])
        self.t_start = state["t_start"]
        self.clock = copy.deepcopy(state["clock"])
        self.failed = state["failed"]
        self.changed = False


if FMI_VERSION == 3:  # pythonfmu3's names of the same calls, and its answer to a failed doStep
    _STEP_FAILED = Fmi3StepResult(status=Fmi2Status.error)  # pythonfmu3 would make a bare False fmi3Discard
    _do_step_rules = ComanipSlave.do_step

    def _do_step_fmi3(self, current_time, step_size):
        return _do_step_rules(self, current_time, step_size) or _STEP_FAILED

    _do_step_fmi3.__doc__ = _do_step_rules.__doc__
    ComanipSlave.do_step = _do_step_fmi3
    def _checked_get(get, type_name, zero):
        """fmi3Get<type_name> through pythonfmu3's ``get``: an unknown value reference or one of another type is
        refused with fmi3Error and a message naming it (pythonfmu3 would raise: fmi3Fatal), and reads as ``zero``.
        (fmi3GetFloat64, the hot call, refuses in ``fast_get_real``'s plan instead.)"""

        def checked(self, vrs):
            try:
                return get(self, vrs)
            except (KeyError, TypeError):
                for vr in vrs:
                    var = self.vars.get(vr)
                    if not isinstance(var, _GET_TYPES[type_name]):
                        self.error(f"fmi3Get{type_name}: {get_refusal(var, vr, type_name)}; nothing was read")
                        return [zero] * len(vrs)
                raise

        checked.__name__ = checked.__qualname__ = f"get_{type_name.lower()}"
        return checked

    _GET_TYPES = {"Int32": Integer, "Boolean": Boolean, "String": String}
    ComanipSlave.get_float64 = fast_get_real
    ComanipSlave.get_int32 = _checked_get(Fmi2Slave.get_int32, "Int32", 0)
    ComanipSlave.get_boolean = _checked_get(Fmi2Slave.get_boolean, "Boolean", False)
    ComanipSlave.get_string = _checked_get(Fmi2Slave.get_string, "String", "")
    ComanipSlave.set_float64 = fast_set_real
    ComanipSlave.set_int32 = ComanipSlave.set_integer
    ComanipSlave.time = property(ComanipSlave.current_time)  # the independent variable, read like any other
