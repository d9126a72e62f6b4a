"""Every function of the FMI 2.0 and 3.0 co-simulation APIs called as a hostile host would (test helper, and the
child process that makes the calls: ``python -m tests.fmi_calls <job.json>``).

The calls go straight to the FMU's C functions through ctypes (fmpy's loaded library: ``slave._functions``), so that
NULL pointers, wrong lengths and value references of the wrong type reach the FMU as a C host would pass them.  The
child prints one JSON line per call *before* it makes it (``{"calling": ...}``) and one after (``{"case": ...,
"status": ...}``), so that an abort or a crash names the call that caused it; the parent
(tests/test_fmi_hostile_calls.py) compares each status with what the standard allows (``expected``).

A job is one FMU: for each state of the co-simulation state machine the FMU reaches (``STATES``) a new instance is
driven into that state, every case of ``cases(fmi)`` is called there, and then the instance runs the rest of the
standard lifecycle (``run``: inputs set, steps of the FMU's fixed step, every Float64/Real output read after each
step); the outputs are printed, to be compared with those of a clean instance (the job's state ``clean``).

The standard's table of allowed calls per state (``ALLOWED``): FMI 2.0.x section 4.2.4, FMI 3.0 section 4.2.1 for
the states a co-simulation FMU without event mode, configuration mode and clocks reaches; where the standard's
versions or the Reference FMUs differ (an fmi3Get in Instantiated, an fmi3Set in Terminated) the call "may" be
refused (``MAY``).
"""

import ctypes
import json
import math
import os
import sys
import tempfile
from ctypes import byref, c_bool, c_char_p, c_double, c_int, c_int32, c_size_t, c_uint32, c_uint64, c_void_p
from dataclasses import dataclass, field

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal")
NOT_NULLED = 90  # an fmi3FreeFMUState / fmi2FreeFMUstate that left the caller's pointer non-NULL
NOT_APPLICABLE = 91  # a case this FMU cannot be asked (it has no variable of the other type)
STATES = ("instantiated", "initialization", "step", "terminated")
I, N, S, T = STATES
ALL = frozenset(STATES)
NONE = frozenset()
STEPS = 20  # macro steps of a run, half before the "step" state's cases and half after
UNKNOWN_VR = 99999
KINDS = ("pythonfmu", "native")  # pythonfmu3 behind comanip's shim for FMI 3.0, pythonfmu behind it for FMI 2.0

# ---- the standard's table: in which states a function may be called (the rest: fmi*Error) --------------------

_GET, _SET = frozenset({N, S, T}), frozenset({I, N, S})
ALLOWED = {
    3: {
        "fmi3SetDebugLogging": ALL, "fmi3EnterInitializationMode": {I}, "fmi3ExitInitializationMode": {N},
        "fmi3EnterEventMode": {S}, "fmi3Terminate": {S}, "fmi3Reset": ALL,
        **{f"fmi3Get{t}": _GET for t in ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                                          "Int64", "UInt64", "Boolean", "String", "Binary")},
        **{f"fmi3Set{t}": _SET for t in ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                                          "Int64", "UInt64", "Boolean", "String", "Binary")},
        "fmi3GetClock": ALL, "fmi3SetClock": ALL,
        "fmi3GetNumberOfVariableDependencies": ALL, "fmi3GetVariableDependencies": ALL,
        "fmi3GetFMUState": ALL, "fmi3SetFMUState": ALL, "fmi3FreeFMUState": ALL,
        "fmi3SerializedFMUStateSize": ALL, "fmi3SerializeFMUState": ALL, "fmi3DeserializeFMUState": ALL,
        "fmi3GetDirectionalDerivative": {N, T}, "fmi3GetAdjointDerivative": {N, T},
        "fmi3EnterConfigurationMode": {I, S}, "fmi3ExitConfigurationMode": NONE,
        **{f: ALL for f in ("fmi3GetIntervalDecimal", "fmi3GetIntervalFraction", "fmi3GetShiftDecimal",
                            "fmi3GetShiftFraction", "fmi3SetIntervalDecimal", "fmi3SetIntervalFraction",
                            "fmi3SetShiftDecimal", "fmi3SetShiftFraction")},
        "fmi3EvaluateDiscreteStates": NONE, "fmi3UpdateDiscreteStates": NONE, "fmi3EnterStepMode": {N},
        "fmi3GetOutputDerivatives": {S, T}, "fmi3DoStep": {S}, "fmi3ActivateModelPartition": NONE,
        **{f: NONE for f in ("fmi3EnterContinuousTimeMode", "fmi3CompletedIntegratorStep", "fmi3SetTime",
                             "fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators",
                             "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates",
                             "fmi3GetNumberOfEventIndicators", "fmi3GetNumberOfContinuousStates")},
    },
    2: {
        "fmi2SetDebugLogging": ALL, "fmi2SetupExperiment": {I}, "fmi2EnterInitializationMode": {I},
        "fmi2ExitInitializationMode": {N}, "fmi2Terminate": {S}, "fmi2Reset": ALL,
        **{f"fmi2Get{t}": _GET for t in ("Real", "Integer", "Boolean", "String")},
        **{f"fmi2Set{t}": _SET for t in ("Real", "Integer", "Boolean", "String")},
        "fmi2GetFMUstate": ALL, "fmi2SetFMUstate": ALL, "fmi2FreeFMUstate": ALL,
        "fmi2SerializedFMUstateSize": ALL, "fmi2SerializeFMUstate": ALL, "fmi2DeSerializeFMUstate": ALL,
        "fmi2GetDirectionalDerivative": {N, S, T}, "fmi2SetRealInputDerivatives": {I, N, S},
        "fmi2GetRealOutputDerivatives": {S, T}, "fmi2DoStep": {S}, "fmi2CancelStep": NONE,
        **{f"fmi2Get{t}Status": {S, T} for t in ("", "Real", "Integer", "Boolean", "String")},
    },
}
# (function, state): where the standard's versions differ (FMI 3.0.1 and the Reference FMUs allow fmi3Get in
# Instantiated and fmi3Set in Terminated; FMI 2.0 and comanip's native twins refuse them), the FMU may refuse or serve
_TYPES3 = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean",
           "String")
MAY = {3: {*((f"fmi3Get{t}", I) for t in _TYPES3), *((f"fmi3Set{t}", T) for t in _TYPES3)}, 2: set()}


@dataclass
class Case:
    """One call: ``function`` (the FMI function it exercises), ``name`` (the variant), ``call(ctx) -> status``.
    ``kind``: "valid" (the FMU serves it where the standard allows it), "misuse" (always fmi*Error), "unsupported"
    (the FMU declares it does not do this: fmi*Error), "may" (fmi*OK or fmi*Error: a choice the standard leaves),
    "status" (an fmi2Get*Status: fmi2OK, fmi2Discard for a status that is not available, or fmi2Error).
    ``transition``: a valid call that moves the state machine, made by ``run`` instead where it is allowed.
    ``only``: the kinds of FMU the case applies to (None: every kind)."""

    function: str
    name: str
    call: object
    kind: str = "valid"
    transition: bool = False
    only: tuple = None


def expected(fmi, case, state):
    """The statuses the standard allows for ``case`` in ``state``: a set of ints."""
    allowed, may = state in ALLOWED[fmi][case.function], (case.function, state) in MAY[fmi]
    if case.kind in ("misuse", "unsupported") or not (allowed or may):
        return {ERROR}
    if case.kind == "may" or may:
        return {OK, ERROR}
    if case.kind == "status":  # FMI 2.0 (4.2.3): fmi2Discard when the status asked for is not available; the
        return {OK, DISCARD, ERROR}  # kinds are defined only after fmi2Pending, which comanip's FMUs never answer
    return {OK}


# ---- the calls ---------------------------------------------------------------------------------------------------

@dataclass
class Ctx:
    """What a case needs: the FMU's C functions, the instance, its variables' value references, the time."""

    f: dict
    inst: object
    real: list  # value references of the Float64 (FMI 3.0) / Real (2.0) variables
    integer: list  # Int32 / Integer
    time: float = 0.0
    h: float = 1e-4
    keep: list = field(default_factory=list)


def _vrs(values):
    return (c_uint32 * max(1, len(values)))(*values)


def _buf(ctx, fn, index, *values, n=1):
    """An array for argument ``index`` of C function ``fn``, of the type its ctypes prototype (fmpy's) wants."""
    return (ctx.f[fn].argtypes[index]._type_ * max(n, len(values)))(*values)


def _vr_real(ctx, n=2):
    return ctx.real[:n]


def _cases3():
    c = []
    getters = ("Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
               "Boolean", "String")
    ctypes_of = {"Float32": ctypes.c_float, "Float64": c_double, "Int8": ctypes.c_int8, "UInt8": ctypes.c_uint8,
                 "Int16": ctypes.c_int16, "UInt16": ctypes.c_uint16, "Int32": c_int32, "UInt32": c_uint32,
                 "Int64": ctypes.c_int64, "UInt64": c_uint64, "Boolean": c_bool, "String": c_char_p}
    for t in getters:
        ct = ctypes_of[t]
        own = {"Float64": "real", "Int32": "integer"}.get(t)
        for verb in ("Get", "Set"):
            fn = f"fmi3{verb}{t}"

            def call(ctx, vrs, n_vr=None, n_values=None, null_vr=False, null_values=False, fn=fn, ct=ct):
                n_vr = len(vrs) if n_vr is None else n_vr
                n_values = n_vr if n_values is None else n_values
                values = (ct * max(1, n_values, n_vr))()
                return ctx.f[fn](ctx.inst, None if null_vr else _vrs(vrs), n_vr, None if null_values else values,
                                 n_values)

            if own is not None and verb == "Get":
                c.append(Case(fn, "own variables", lambda x, call=call, own=own: call(x, getattr(x, own)[:2])))
            else:  # a set of no variable: served, changes nothing (a set of a real one is part of the run)
                c.append(Case(fn, "no variables", lambda x, call=call: call(x, []),
                              kind="valid" if own else "may"))
            other = "integer" if own == "real" else "real"
            c += [
                Case(fn, "a variable of another type", lambda x, call=call, o=other: call(x, getattr(x, o)[:1])
                     if getattr(x, o) else NOT_APPLICABLE, "misuse"),
                Case(fn, "an unknown value reference", lambda x, call=call: call(x, [UNKNOWN_VR]), "misuse"),
                Case(fn, "valueReferences NULL, nvr 2", lambda x, call=call: call(x, [0, 1], null_vr=True), "misuse"),
                Case(fn, "values NULL, nvr 2", lambda x, call=call: call(x, _vr_real(x), null_values=True), "misuse"),
            ]
            if own is not None:
                c += [Case(fn, "nValues < nvr",
                           lambda x, call=call, own=own: call(x, getattr(x, own)[:1] * 2, n_values=1), "misuse"),
                      Case(fn, "nValues > nvr", lambda x, call=call, own=own: call(x, getattr(x, own)[:1], n_values=3),
                           "misuse")]
    for verb in ("Get", "Set"):
        fn = f"fmi3{verb}Binary"
        c.append(Case(fn, "one variable", lambda x, fn=fn: x.f[fn](
            x.inst, _vrs(x.real[:1]), 1, _buf(x, fn, 3), _buf(x, fn, 4), 1), "unsupported"))
        fn = f"fmi3{verb}Clock"
        c.append(Case(fn, "one variable", lambda x, fn=fn: x.f[fn](x.inst, _vrs(x.real[:1]), 1, _buf(x, fn, 3)),
                      "unsupported"))

    def fmu_state(x):
        state = c_void_p()
        worst = max(x.f["fmi3GetFMUState"](x.inst, byref(state)), x.f["fmi3SetFMUState"](x.inst, state),
                    x.f["fmi3FreeFMUState"](x.inst, byref(state)))
        return NOT_NULLED if state.value is not None else worst

    def stale_state(x):
        state = c_void_p()
        x.f["fmi3GetFMUState"](x.inst, byref(state))
        copy = c_void_p(state.value)
        x.f["fmi3FreeFMUState"](x.inst, byref(state))
        return x.f["fmi3SetFMUState"](x.inst, copy)

    def double_free(x):
        state = c_void_p()
        x.f["fmi3GetFMUState"](x.inst, byref(state))
        copy = c_void_p(state.value)
        x.f["fmi3FreeFMUState"](x.inst, byref(state))
        return x.f["fmi3FreeFMUState"](x.inst, byref(copy))

    def made_up_state(x):
        fake = (ctypes.c_char * 64)()
        x.keep.append(fake)
        return x.f["fmi3SetFMUState"](x.inst, ctypes.cast(fake, c_void_p))

    c += [
        Case("fmi3SetDebugLogging", "on, no categories", lambda x: x.f["fmi3SetDebugLogging"](x.inst, True, 0, None)),
        Case("fmi3SetDebugLogging", "categories NULL, nCategories 1",
             lambda x: x.f["fmi3SetDebugLogging"](x.inst, True, 1, None), "may"),
        Case("fmi3GetFMUState", "get, set, free (the caller's pointer NULL after)", fmu_state),
        Case("fmi3GetFMUState", "FMUState NULL", lambda x: x.f["fmi3GetFMUState"](x.inst, None), "misuse"),
        Case("fmi3SetFMUState", "FMUState NULL", lambda x: x.f["fmi3SetFMUState"](x.inst, None), "misuse"),
        Case("fmi3SetFMUState", "a freed FMU state (a stale copy)", stale_state, "misuse", only=("pythonfmu",)),
        Case("fmi3SetFMUState", "a made-up FMU state", made_up_state, "misuse", only=("pythonfmu",)),
        Case("fmi3FreeFMUState", "FMUState NULL", lambda x: x.f["fmi3FreeFMUState"](x.inst, None)),
        Case("fmi3FreeFMUState", "*FMUState NULL", lambda x: x.f["fmi3FreeFMUState"](x.inst, byref(c_void_p()))),
        Case("fmi3FreeFMUState", "freed twice (a stale copy)", double_free, "misuse", only=("pythonfmu",)),
        Case("fmi3SerializedFMUStateSize", "size",
             lambda x: x.f["fmi3SerializedFMUStateSize"](x.inst, None, byref(c_size_t())), "unsupported"),
        Case("fmi3SerializeFMUState", "into 16 bytes",
             lambda x: x.f["fmi3SerializeFMUState"](x.inst, None, (ctypes.c_uint8 * 16)(), 16), "unsupported"),
        Case("fmi3DeserializeFMUState", "16 bytes",
             lambda x: x.f["fmi3DeserializeFMUState"](x.inst, (ctypes.c_uint8 * 16)(), 16, byref(c_void_p())),
             "unsupported"),
        Case("fmi3GetNumberOfVariableDependencies", "an output",
             lambda x: x.f["fmi3GetNumberOfVariableDependencies"](x.inst, x.real[-1], byref(c_size_t()))),
        Case("fmi3GetNumberOfVariableDependencies", "nDependencies NULL",
             lambda x: x.f["fmi3GetNumberOfVariableDependencies"](x.inst, x.real[-1], None), "misuse"),
        Case("fmi3GetNumberOfVariableDependencies", "an unknown value reference",
             lambda x: x.f["fmi3GetNumberOfVariableDependencies"](x.inst, UNKNOWN_VR, byref(c_size_t())), "misuse"),
        Case("fmi3GetVariableDependencies", "none",
             lambda x: x.f["fmi3GetVariableDependencies"](x.inst, x.real[-1], None, None, None, None, 0)),
        Case("fmi3GetVariableDependencies", "nDependencies 5, arrays NULL",
             lambda x: x.f["fmi3GetVariableDependencies"](x.inst, x.real[-1], None, None, None, None, 5), "misuse"),
    ]
    for fn in ("fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative"):
        c.append(Case(fn, "one by one", lambda x, fn=fn: x.f[fn](
            x.inst, _vrs(x.real[-1:]), 1, _vrs(x.real[:1]), 1, (c_double * 1)(1.0), 1, (c_double * 1)(), 1),
            "unsupported"))
    c.append(Case("fmi3GetOutputDerivatives", "first order", lambda x: x.f["fmi3GetOutputDerivatives"](
        x.inst, _vrs(x.real[-1:]), 1, (c_int32 * 1)(1), (c_double * 1)(), 1), "unsupported"))
    for fn in ("fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode", "fmi3EnterEventMode",
               "fmi3EvaluateDiscreteStates", "fmi3EnterStepMode", "fmi3EnterContinuousTimeMode"):
        c.append(Case(fn, "", lambda x, fn=fn: x.f[fn](x.inst), "unsupported"))
    c.append(Case("fmi3UpdateDiscreteStates", "", lambda x: x.f["fmi3UpdateDiscreteStates"](
        x.inst, *(byref(c_bool()) for _ in range(5)), byref(c_double())), "unsupported"))
    c.append(Case("fmi3ActivateModelPartition", "", lambda x: x.f["fmi3ActivateModelPartition"](x.inst, 0, 0.0),
                  "unsupported"))
    for fn in ("fmi3GetIntervalDecimal", "fmi3GetIntervalFraction", "fmi3GetShiftDecimal", "fmi3GetShiftFraction",
               "fmi3SetIntervalDecimal", "fmi3SetIntervalFraction", "fmi3SetShiftDecimal", "fmi3SetShiftFraction"):
        c.append(Case(fn, "one clock", lambda x, fn=fn: x.f[fn](
            x.inst, _vrs([0]), 1, *(_buf(x, fn, k) for k in range(3, len(x.f[fn].argtypes)))), "unsupported"))
    c += [
        Case("fmi3CompletedIntegratorStep", "", lambda x: x.f["fmi3CompletedIntegratorStep"](
            x.inst, True, byref(c_bool()), byref(c_bool())), "unsupported"),
        Case("fmi3SetTime", "", lambda x: x.f["fmi3SetTime"](x.inst, 0.0), "unsupported"),
        Case("fmi3GetNumberOfEventIndicators", "",
             lambda x: x.f["fmi3GetNumberOfEventIndicators"](x.inst, byref(c_size_t())), "unsupported"),
        Case("fmi3GetNumberOfContinuousStates", "",
             lambda x: x.f["fmi3GetNumberOfContinuousStates"](x.inst, byref(c_size_t())), "unsupported"),
    ]
    for fn in ("fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators",
               "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates"):
        c.append(Case(fn, "two", lambda x, fn=fn: x.f[fn](x.inst, (c_double * 2)(), 2), "unsupported"))

    def step(x, t=None, h=None, nulls=False):
        flags = [c_bool(), c_bool(), c_bool()]
        last = c_double()
        ptrs = (None,) * 4 if nulls else (*map(byref, flags), byref(last))
        return x.f["fmi3DoStep"](x.inst, x.time if t is None else t, x.h if h is None else h, False, *ptrs)

    c += [
        Case("fmi3EnterInitializationMode", "startTime 0",
             lambda x: x.f["fmi3EnterInitializationMode"](x.inst, False, 0.0, 0.0, False, 0.0), transition=True),
        Case("fmi3EnterInitializationMode", "startTime NaN",
             lambda x: x.f["fmi3EnterInitializationMode"](x.inst, False, 0.0, math.nan, False, 0.0), "misuse"),
        Case("fmi3EnterInitializationMode", "stopTime before startTime",
             lambda x: x.f["fmi3EnterInitializationMode"](x.inst, False, 0.0, 0.0, True, -1.0), "misuse",
             only=("pythonfmu",)),
        Case("fmi3ExitInitializationMode", "", lambda x: x.f["fmi3ExitInitializationMode"](x.inst), transition=True),
        Case("fmi3Terminate", "", lambda x: x.f["fmi3Terminate"](x.inst), transition=True),
        Case("fmi3Reset", "", lambda x: x.f["fmi3Reset"](x.inst), transition=True),
        Case("fmi3DoStep", "one step", step, transition=True),
        Case("fmi3DoStep", "a negative step", lambda x: step(x, h=-x.h), "misuse"),
        Case("fmi3DoStep", "a NaN step", lambda x: step(x, h=math.nan), "misuse"),
        Case("fmi3DoStep", "a jump of the communication point", lambda x: step(x, t=x.time + 1.0), "misuse"),
        Case("fmi3DoStep", "output pointers NULL", lambda x: step(x, nulls=True), "misuse", only=("pythonfmu",)),
    ]
    return c


def _cases2():
    c = []
    types = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p}
    for t, ct in types.items():
        own = {"Real": "real", "Integer": "integer"}.get(t)
        for verb in ("Get", "Set"):
            fn = f"fmi2{verb}{t}"

            def call(ctx, vrs, null_vr=False, null_values=False, fn=fn, ct=ct, t=t, verb=verb):
                values = (ct * max(1, len(vrs)))()
                if t == "String" and verb == "Set":
                    values = (ct * max(1, len(vrs)))(*([b""] * max(1, len(vrs))))
                return ctx.f[fn](ctx.inst, None if null_vr else _vrs(vrs), len(vrs), None if null_values else values)

            if own is not None and verb == "Get":
                c.append(Case(fn, "own variables", lambda x, call=call, own=own: call(x, getattr(x, own)[:2])))
            else:
                c.append(Case(fn, "no variables", lambda x, call=call: call(x, [])))
            other = "integer" if own == "real" else "real"
            c += [
                Case(fn, "a variable of another type", lambda x, call=call, o=other: call(x, getattr(x, o)[:1])
                     if getattr(x, o) else NOT_APPLICABLE, "misuse"),
                Case(fn, "an unknown value reference", lambda x, call=call: call(x, [UNKNOWN_VR]), "misuse"),
                Case(fn, "vr NULL, nvr 2", lambda x, call=call: call(x, [0, 1], null_vr=True), "misuse"),
                Case(fn, "value NULL, nvr 2", lambda x, call=call: call(x, _vr_real(x), null_values=True), "misuse"),
            ]

    def fmu_state(x):
        state = c_void_p()
        worst = max(x.f["fmi2GetFMUstate"](x.inst, byref(state)), x.f["fmi2SetFMUstate"](x.inst, state),
                    x.f["fmi2FreeFMUstate"](x.inst, byref(state)))
        return NOT_NULLED if state.value is not None else worst

    def step(x, t=None, h=None):
        return x.f["fmi2DoStep"](x.inst, x.time if t is None else t, x.h if h is None else h, True)

    c += [
        Case("fmi2SetDebugLogging", "on, no categories", lambda x: x.f["fmi2SetDebugLogging"](x.inst, 1, 0, None)),
        Case("fmi2SetupExperiment", "startTime 0", lambda x: x.f["fmi2SetupExperiment"](x.inst, 0, 0.0, 0.0, 0, 0.0)),
        Case("fmi2SetupExperiment", "startTime NaN",
             lambda x: x.f["fmi2SetupExperiment"](x.inst, 0, 0.0, math.nan, 0, 0.0), "misuse"),
        Case("fmi2SetupExperiment", "stopTime before startTime",
             lambda x: x.f["fmi2SetupExperiment"](x.inst, 0, 0.0, 0.0, 1, -1.0), "misuse"),
        Case("fmi2GetFMUstate", "get, set, free (the caller's pointer NULL after)", fmu_state),
        Case("fmi2GetFMUstate", "FMUstate NULL", lambda x: x.f["fmi2GetFMUstate"](x.inst, None), "misuse"),
        Case("fmi2SetFMUstate", "FMUstate NULL", lambda x: x.f["fmi2SetFMUstate"](x.inst, None), "misuse"),
        Case("fmi2FreeFMUstate", "*FMUstate NULL", lambda x: x.f["fmi2FreeFMUstate"](x.inst, byref(c_void_p()))),
        Case("fmi2SerializedFMUstateSize", "size",
             lambda x: x.f["fmi2SerializedFMUstateSize"](x.inst, None, byref(c_size_t())), "unsupported"),
        Case("fmi2SerializeFMUstate", "into 16 bytes",
             lambda x: x.f["fmi2SerializeFMUstate"](x.inst, None, (ctypes.c_char * 16)(), 16), "unsupported"),
        Case("fmi2DeSerializeFMUstate", "16 bytes",
             lambda x: x.f["fmi2DeSerializeFMUstate"](x.inst, (ctypes.c_char * 16)(), 16, byref(c_void_p())),
             "unsupported"),
        Case("fmi2GetDirectionalDerivative", "one by one", lambda x: x.f["fmi2GetDirectionalDerivative"](
            x.inst, _vrs(x.real[-1:]), 1, _vrs(x.real[:1]), 1, (c_double * 1)(1.0), (c_double * 1)()), "unsupported"),
        Case("fmi2SetRealInputDerivatives", "first order", lambda x: x.f["fmi2SetRealInputDerivatives"](
            x.inst, _vrs(x.real[:1]), 1, (c_int * 1)(1), (c_double * 1)(0.0)), "unsupported"),
        Case("fmi2GetRealOutputDerivatives", "first order", lambda x: x.f["fmi2GetRealOutputDerivatives"](
            x.inst, _vrs(x.real[-1:]), 1, (c_int * 1)(1), (c_double * 1)()), "unsupported"),
        Case("fmi2CancelStep", "", lambda x: x.f["fmi2CancelStep"](x.inst), "misuse"),
        Case("fmi2GetStatus", "fmi2DoStepStatus", lambda x: x.f["fmi2GetStatus"](x.inst, 0, byref(c_int())), "status"),
        Case("fmi2GetRealStatus", "fmi2LastSuccessfulTime",
             lambda x: x.f["fmi2GetRealStatus"](x.inst, 2, byref(c_double())), "status"),
        Case("fmi2GetIntegerStatus", "fmi2DoStepStatus",
             lambda x: x.f["fmi2GetIntegerStatus"](x.inst, 0, byref(c_int())), "status"),
        Case("fmi2GetBooleanStatus", "fmi2Terminated",
             lambda x: x.f["fmi2GetBooleanStatus"](x.inst, 3, byref(c_int())), "status"),
        Case("fmi2GetStringStatus", "fmi2PendingStatus",
             lambda x: x.f["fmi2GetStringStatus"](x.inst, 1, byref(c_char_p())), "status"),
        Case("fmi2EnterInitializationMode", "", lambda x: x.f["fmi2EnterInitializationMode"](x.inst), transition=True),
        Case("fmi2ExitInitializationMode", "", lambda x: x.f["fmi2ExitInitializationMode"](x.inst), transition=True),
        Case("fmi2Terminate", "", lambda x: x.f["fmi2Terminate"](x.inst), transition=True),
        Case("fmi2Reset", "", lambda x: x.f["fmi2Reset"](x.inst), transition=True),
        Case("fmi2DoStep", "one step", step, transition=True),
        Case("fmi2DoStep", "a negative step", lambda x: step(x, h=-x.h), "misuse"),
        Case("fmi2DoStep", "a NaN step", lambda x: step(x, h=math.nan), "misuse"),
        Case("fmi2DoStep", "a jump of the communication point", lambda x: step(x, t=x.time + 1.0), "misuse"),
    ]
    return c


def cases(fmi):
    """Every case of FMI version ``fmi``'s API (``Case``), in the order they are called."""
    return _cases3() if fmi == 3 else _cases2()


def case_id(case):
    return f"{case.function}: {case.name}" if case.name else case.function


# ---- the child: one FMU -------------------------------------------------------------------------------------------

class _Host:
    """The FMU's library loaded by fmpy (its C functions in ``f``), instances made and logged here."""

    def __init__(self, fmi, path):
        from fmpy import extract, read_model_description

        self.fmi, self.md = fmi, read_model_description(path)
        self.dir = extract(path)
        kwargs = dict(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=self.md.coSimulation.modelIdentifier,
                      instanceName="hostile")
        if fmi == 3:
            from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

            self.slave = FMU3Slave(**kwargs)
            self.logger = fmi3LogMessageCallback(lambda env, status, category, message: self._log(status, message))
            self.no_update = self.f_type("fmi3InstantiateCoSimulation", -1)()  # a NULL intermediateUpdate
        else:
            from fmpy.fmi2 import (
                FMU2Slave,
                fmi2CallbackAllocateMemoryTYPE,
                fmi2CallbackFreeMemoryTYPE,
                fmi2CallbackFunctions,
                fmi2CallbackLoggerTYPE,
            )

            self.slave = FMU2Slave(**kwargs)
            libc = ctypes.CDLL(None)
            libc.calloc.restype, libc.calloc.argtypes = c_void_p, [c_size_t, c_size_t]
            libc.free.argtypes = [c_void_p]
            self.callbacks = fmi2CallbackFunctions()
            self.callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: self._log(status, msg))
            self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
            self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
        self.f = self.slave._functions
        self.errors_logged = 0
        kind = {"Float64", "Real"}
        variables = self.md.modelVariables
        self.real = [v.valueReference for v in variables if v.type in kind and v.causality != "independent"]
        self.integer = [v.valueReference for v in variables if v.type in ("Int32", "Integer")]
        self.inputs = [v for v in variables if v.type in kind and v.causality == "input"]
        self.outputs = [v.valueReference for v in variables if v.type in kind and v.causality == "output"]
        # the real list ordered so that real[-1] is an output (dependencies are asked of it)
        self.real = [vr for vr in self.real if vr not in self.outputs] + self.outputs
        self.h = float(getattr(self.md.coSimulation, "fixedInternalStepSize", None) or 1e-4)

    def f_type(self, name, index):
        return self.slave._functions[name].argtypes[index]

    def _log(self, status, message):
        if status >= ERROR:
            self.errors_logged += 1
            sys.stderr.write(f"[{STATUS_NAMES[status]}] {message.decode(errors='replace') if message else ''}\n")

    def resources(self, trailing=True):
        path = os.path.join(self.dir, "resources")
        return path + os.sep if trailing and self.fmi == 3 else path

    def instantiate(self, token=None, resources=None):
        """An instance (its handle, or None); ``token``/``resources`` replace the right ones."""
        token = (self.md.instantiationToken if self.fmi == 3 else self.md.guid) if token is None else token
        if self.fmi == 3:
            where = self.resources() if resources is None else resources
            inst = self.f["fmi3InstantiateCoSimulation"](
                b"hostile", token and token.encode(), where and where.encode(), False, False, False, False, None, 0,
                None, self.logger, self.no_update)
        else:
            from pathlib import Path

            where = Path(self.resources()).as_uri() if resources is None else resources
            inst = self.f["fmi2Instantiate"](b"hostile", 1, token and token.encode(), where and where.encode(),
                                             byref(self.callbacks), False, False)
        return inst or None

    def free(self, inst):
        self.f["fmi3FreeInstance" if self.fmi == 3 else "fmi2FreeInstance"](inst)


def _emit(**record):
    sys.stdout.write(json.dumps(record) + "\n")
    sys.stdout.flush()


def _call(host, ctx, label, fn):
    _emit(calling=label)
    before = host.errors_logged
    status = fn(ctx)
    _emit(case=label, status=int(status), logged=host.errors_logged - before)


class _Life:
    """The standard lifecycle of one instance, step by step: ``advance(to)`` moves it to state ``to``, ``run``
    the rest: inputs set before each step (start + 1e-3 k), every output read after it."""

    def __init__(self, host, ctx):
        self.host, self.ctx, self.k, self.outputs, self.fmi = host, ctx, 0, [], host.fmi

    def _check(self, status, what):
        if status > WARNING:
            raise RuntimeError(f"{what}: status {status}")

    def enter(self):
        f, i = self.host.f, self.ctx.inst
        if self.fmi == 3:
            self._check(f["fmi3EnterInitializationMode"](i, False, 0.0, 0.0, False, 0.0), "enter")
        else:
            self._check(f["fmi2SetupExperiment"](i, 0, 0.0, 0.0, 0, 0.0), "setup")
            self._check(f["fmi2EnterInitializationMode"](i), "enter")

    def exit(self):
        self._check(self.host.f[f"fmi{self.fmi}ExitInitializationMode"](self.ctx.inst), "exit")

    def steps(self, n):
        f, x = self.host.f, self.ctx
        suffix = "Float64" if self.fmi == 3 else "Real"
        for _ in range(n):
            if self.host.inputs:
                vrs = [v.valueReference for v in self.host.inputs]
                vals = [float(v.start or 0.0) + 1e-3 * self.k for v in self.host.inputs]
                args = (x.inst, _vrs(vrs), len(vrs), (c_double * len(vals))(*vals))
                self._check(f[f"fmi{self.fmi}Set{suffix}"](*args, *((len(vals),) if self.fmi == 3 else ())), "set")
            if self.fmi == 3:
                flags, last = [c_bool(), c_bool(), c_bool()], c_double()
                st = f["fmi3DoStep"](x.inst, x.time, x.h, False, *map(byref, flags), byref(last))
            else:
                st = f["fmi2DoStep"](x.inst, x.time, x.h, True)
            self._check(st, f"step {self.k}")
            self.k += 1
            x.time = self.k * x.h
            out = (c_double * len(self.host.outputs))()
            n_out = len(self.host.outputs)
            args = (x.inst, _vrs(self.host.outputs), n_out, out, *((n_out,) if self.fmi == 3 else ()))
            self._check(f[f"fmi{self.fmi}Get{suffix}"](*args), "get")
            self.outputs.append([v.hex() for v in out])  # bit for bit

    def terminate(self):
        self._check(self.host.f[f"fmi{self.fmi}Terminate"](self.ctx.inst), "terminate")

    def reset(self):
        self._check(self.host.f[f"fmi{self.fmi}Reset"](self.ctx.inst), "reset")
        self.k, self.ctx.time, self.outputs = 0, 0.0, []


def _battery(host, ctx, kind, fmi, state):
    for case in cases(fmi):
        if case.only is not None and kind not in case.only:
            continue
        if case.transition and state in ALLOWED[fmi][case.function]:
            continue  # made by the lifecycle
        _call(host, ctx, case_id(case), case.call)


def _run_state(host, kind, fmi, state):
    inst = host.instantiate()
    if inst is None:
        raise RuntimeError("instantiation failed")
    ctx = Ctx(host.f, inst, host.real, host.integer, h=host.h)
    life = _Life(host, ctx)
    if state == I:
        _battery(host, ctx, kind, fmi, state)
    life.enter()
    if state == N:
        _battery(host, ctx, kind, fmi, state)
    life.exit()
    life.steps(STEPS // 2)
    if state == S:
        _battery(host, ctx, kind, fmi, state)
    life.steps(STEPS - STEPS // 2)
    if state == T:  # a whole run, its end, the cases, then a reset and a whole run again
        life.terminate()
        _battery(host, ctx, kind, fmi, state)
        life.reset()
        life.enter()
        life.exit()
        life.steps(STEPS)
    life.terminate()
    host.free(inst)
    _emit(outputs=life.outputs, state=state)


def _run_null_instance(host, fmi):
    """Every case with instance NULL: fmi*Error, no crash."""
    ctx = Ctx(host.f, None, host.real, host.integer, h=host.h)
    for case in cases(fmi):
        _call(host, ctx, "NULL instance: " + case_id(case), case.call)
    _emit(calling="NULL instance: FreeInstance")
    host.free(None)
    _emit(case="NULL instance: FreeInstance", status=OK, logged=0)


def instantiation_cases(fmi):
    """(name, keyword arguments of _Host.instantiate, whether an instance must come of it, kinds or None)."""
    elsewhere = tempfile.gettempdir()
    if fmi == 3:
        return [("the right token and resources folder", {}, True, None),
                ("the resources folder without its trailing separator", {"resources": "<resources, no separator>"},
                 True, None),
                ("a wrong instantiationToken", {"token": "{00000000-0000-0000-0000-000000000000}"}, False, None),
                ("instantiationToken NULL", {"token": ""}, False, None),
                ("a file:// URI for resourcePath", {"resources": "<resources as a URI>"}, False, None),
                ("a folder that does not exist", {"resources": "/nonexistent/comanip/resources/"}, False, None),
                ("another folder", {"resources": elsewhere + os.sep}, False, ("pythonfmu",))]
    return [("the right GUID and resource location", {}, True, None),
            ("a wrong GUID", {"token": "{00000000-0000-0000-0000-000000000000}"}, False, None),
            ("a folder that does not exist", {"resources": "file:///nonexistent/comanip/resources"}, False, None)]


def _run_instantiation(host, kind, fmi):
    from pathlib import Path

    for name, kwargs, wanted, only in instantiation_cases(fmi):
        if only is not None and kind not in only:
            continue
        kwargs = dict(kwargs)
        if kwargs.get("resources") == "<resources, no separator>":
            kwargs["resources"] = host.resources(trailing=False)
        elif kwargs.get("resources") == "<resources as a URI>":
            kwargs["resources"] = Path(host.resources()).as_uri() + "/"
        if kwargs.get("token") == "":
            kwargs["token"] = None
            token_null = True
        else:
            token_null = False
        _emit(calling="instantiate: " + name)
        before = host.errors_logged
        if token_null:
            inst = _instantiate_null_token(host)
        else:
            inst = host.instantiate(**kwargs)
        _emit(case="instantiate: " + name, instance=inst is not None, wanted=wanted,
              logged=host.errors_logged - before)
        if inst is not None:
            host.free(inst)
    if fmi == 3:
        _emit(calling="instantiate: Model Exchange")
        inst = host.f["fmi3InstantiateModelExchange"](b"me", host.md.instantiationToken.encode(),
                                                      host.resources().encode(), False, False, None, host.logger)
        _emit(case="instantiate: Model Exchange", instance=bool(inst), wanted=False, logged=1)
    else:
        _emit(calling="instantiate: Model Exchange")
        inst = host.f["fmi2Instantiate"](b"me", 0, host.md.guid.encode(),
                                         Path(host.resources()).as_uri().encode(), byref(host.callbacks), False, False)
        _emit(case="instantiate: Model Exchange", instance=bool(inst), wanted=False, logged=1)


def _instantiate_null_token(host):
    if host.fmi == 3:
        return host.f["fmi3InstantiateCoSimulation"](
            b"hostile", None, host.resources().encode(), False, False, False, False, None, 0, None, host.logger,
            host.no_update) or None
    from pathlib import Path

    return host.f["fmi2Instantiate"](b"hostile", 1, None, Path(host.resources()).as_uri().encode(),
                                     byref(host.callbacks), False, False) or None


def main(job):
    """job: {"fmi": 2|3, "kind": "pythonfmu"|"native", "path": FMU, "states": [...]} (a state, "clean", "null",
    "instantiate")."""
    host = _Host(job["fmi"], job["path"])
    for state in job["states"]:
        _emit(begin=state)
        if state == "clean":
            inst = host.instantiate()
            ctx = Ctx(host.f, inst, host.real, host.integer, h=host.h)
            life = _Life(host, ctx)
            life.enter()
            life.exit()
            life.steps(STEPS)
            life.terminate()
            host.free(inst)
            _emit(outputs=life.outputs, state="clean")
        elif state == "null":
            _run_null_instance(host, job["fmi"])
        elif state == "instantiate":
            _run_instantiation(host, job["kind"], job["fmi"])
        else:
            _run_state(host, job["kind"], job["fmi"], state)
    _emit(done=True)


if __name__ == "__main__":
    with open(sys.argv[1]) as stream:
        main(json.load(stream))
    sys.stdout.flush()
    os._exit(0)  # (no teardown noise: what was to be said is said)
