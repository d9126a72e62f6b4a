"""The C twins of the three models (plant/c, controller/c; docs/native-twins.md) compiled and loaded with ctypes.

``load(folder)`` compiles the models' sources with the machine's C compiler (``$CC``, else ``cc``) as the
contract says, ``-std=c99 -O2 -ffp-contract=off -fPIC -shared ... -lm``, once per set of sources into ``folder``
(a library named after their digest), and loads it; a session fixture calls it once.  ``NativePlant``,
``NativeHuman`` and ``NativeController`` wrap a C model each with the methods of the Python model of the same name
(``ArmPlant``, ``HumanOperator``, ``EstimateScaleController``) and are built from the same parameter values as
``make_plant``, ``make_human`` and ``make_controller``; a failed call raises ``NativeFault`` with the fault's name
(plant/faults.py) and the message in the C model's ``why``.

The ctypes structures below mirror the C structs field by field; a small extra source compiled with them reports
``sizeof`` of each, which ``load`` checks against ctypes' before any test runs.
"""

import ctypes
import hashlib
import os
import subprocess
from pathlib import Path

import comanip.controller
import comanip.plant
from comanip.controller.parameters import CONTROLLER_PARAMETERS, MAX_P
from comanip.plant.parameters import HUMAN_PARAMETERS, MAX_MASS_POINTS, PLANT_PARAMETERS, merged

from tests.optional import c_compiler

__all__ = ["FLAGS", "SOURCES", "load", "NativeFault", "NativePlant", "NativeHuman", "NativeController"]

FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")
PLANT_C = Path(comanip.plant.__file__).parent / "c"
CONTROLLER_C = Path(comanip.controller.__file__).parent / "c"
SOURCES = tuple([PLANT_C / name for name in ("comanip_c.c", "validation.c", "arm_plant.c", "human.c")]
                + [CONTROLLER_C / "controller.c"])
HEADERS = tuple([PLANT_C / name for name in ("comanip_c.h", "validation.h", "arm_plant.h", "human.h")]
                + [CONTROLLER_C / "controller.h"])
FAULT_NAMES = ("ok", "diverged", "parameter", "step", "call", "input", "failed")  # cm_fault's order

# the test's own translation unit: the structs' sizes as C lays them out
_SIZES_C = """
#include "arm_plant.h"
#include "human.h"
#include "controller.h"
#include <stddef.h>
size_t cm_test_sizeof(int which)
{
    switch (which) {
    case 0: return sizeof(cm_plant_params);
    case 1: return sizeof(cm_arm_plant);
    case 2: return sizeof(cm_human_params);
    case 3: return sizeof(cm_human);
    case 4: return sizeof(cm_controller_params);
    case 5: return sizeof(cm_controller);
    default: return sizeof(cm_message);
    }
}
"""

D = ctypes.c_double
I = ctypes.c_int  # noqa: E741 - C's int


class Message(ctypes.Structure):
    _fields_ = [("text", ctypes.c_char * 1024)]


MASS_POINTS = MAX_MASS_POINTS  # CM_MAX_MASS_POINTS
MASS_LAW_FIELDS = ([("m_law", I)] + [(name, D) for name in ("m_a", "m_b", "m_period", "m_start")] + [("m_points", I)]
                   + [("m_t", D * MASS_POINTS), ("m_m", D * MASS_POINTS)])


class PlantParams(ctypes.Structure):
    _fields_ = ([(name, D) for name in ("l1", "l2", "m1", "m2", "J1", "J2", "q1_0", "q2_0", "m_final", "m_delta",
                                        "m_tau")] + MASS_LAW_FIELDS + [("substeps", I)])


class ArmPlantState(ctypes.Structure):
    _fields_ = ([(name, D) for name in ("l1", "l2", "m11", "m22", "k", "l11", "l22", "l12", "m_final", "m_delta",
                                        "m_tau")]
                + MASS_LAW_FIELDS + [("substeps", I)]
                + [(name, D) for name in ("q1_0", "q2_0", "dq1_0", "dq2_0", "th1", "th2", "dth1", "dth2", "s1", "c1",
                                          "s2", "c2", "x", "y", "vx", "vy")]
                + [("known", I)]
                + [(name, D) for name in ("known_t", "known_a11", "known_a22", "known_km", "known_p")]
                + [("has_outputs", I), ("outputs", D * 9)])


class HumanParams(ctypes.Structure):
    _fields_ = [(name, D) for name in ("K", "T_z", "T_p", "F_max", "dx_d", "dy_d", "t_move")]


class HumanState(ctypes.Structure):
    _fields_ = ([("params", HumanParams)] + [(name, D) for name in ("h", "t_start", "a", "D", "g", "zx", "zy")]
                + [("has_origin", I), ("origin_x", D), ("origin_y", D)])


class ControllerParams(ctypes.Structure):
    _fields_ = ([(name, D) for name in ("l1", "l2", "m1", "m2", "J1", "J2")] + [("p", I), ("K", D * 6)]
                + [(name, D) for name in ("T", "T0", "Phi", "M_min", "M_max", "h")]
                + [("mode", I), ("delay_steps", I), ("F_H_max", D), ("first_sample", I)])


class ControllerState(ctypes.Structure):
    _fields_ = ([("params", ControllerParams)]
                + [(name, D) for name in ("l1", "l2", "m11", "m22", "k", "h", "t_start")]
                + [("baseline", I), ("n_T", D), ("n_T0", D), ("D", I)]
                + [(name, D) for name in ("M_min", "psi", "f_bound", "tau_bound")]
                + [("p", I), ("gains", D * 6), ("est_h", D), ("eta_x", D * 5), ("eta_y", D * 5)]
                + [("has_prev", I), ("prev_dq1", D), ("prev_dq2", D), ("hold_x", D), ("hold_y", D)]
                + [("n_sent", I), ("sent_x", D * 5), ("sent_y", D * 5), ("stale", I)])


_STRUCTS = (PlantParams, ArmPlantState, HumanParams, HumanState, ControllerParams, ControllerState, Message)

_P = ctypes.POINTER
_SIGNATURES = {  # name: (restype, argtypes)
    "cm_fault_name": (ctypes.c_char_p, [I]),
    "cm_repr": (ctypes.c_char_p, [ctypes.c_char_p, ctypes.c_size_t, D]),
    "cm_repr_int": (ctypes.c_char_p, [ctypes.c_char_p, ctypes.c_size_t, ctypes.c_longlong]),
    "cm_format_g": (ctypes.c_char_p, [ctypes.c_char_p, ctypes.c_size_t, D, I]),
    "cm_round_half_even": (D, [D]),
    "cm_require_multiple_of_step": (I, [ctypes.c_char_p, D, D, _P(D), _P(Message)]),
    "cm_check_schedule": (I, [D, D, D, D, _P(D), _P(D), _P(Message)]),
    "cm_arm_plant_init": (I, [_P(ArmPlantState), _P(PlantParams), _P(Message)]),
    "cm_arm_plant_reset": (None, [_P(ArmPlantState)]),
    "cm_arm_plant_set_state": (None, [_P(ArmPlantState), D, D, D, D]),
    "cm_arm_plant_mass": (I, [_P(ArmPlantState), D, _P(D), _P(Message)]),
    "cm_arm_plant_outputs": (None, [_P(ArmPlantState), D, D * 9]),
    "cm_arm_plant_step": (I, [_P(ArmPlantState), D, D, D, D, D, D, D * 9, _P(Message)]),
    "cm_human_init": (I, [_P(HumanState), _P(HumanParams), D, D, _P(Message)]),
    "cm_human_retune": (I, [_P(HumanState), _P(HumanParams), D, _P(Message)]),
    "cm_human_reset": (None, [_P(HumanState)]),
    "cm_human_step": (None, [_P(HumanState), D, D, D, D * 4]),
    "cm_minimum_jerk": (D, [D, D]),
    "cm_controller_init": (I, [_P(ControllerState), _P(ControllerParams), D, _P(Message)]),
    "cm_controller_retune": (I, [_P(ControllerState), _P(ControllerParams), _P(Message)]),
    "cm_controller_reset": (None, [_P(ControllerState)]),
    "cm_controller_step": (I, [_P(ControllerState), D, D, D, D, D, D * 7, _P(Message)]),
    "cm_test_sizeof": (ctypes.c_size_t, [I]),
}


def load(folder):
    """The models' C library, compiled into ``folder`` (once per content of the sources and flags) and loaded."""
    cc = c_compiler()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(" ".join((cc, *FLAGS)).encode())
    for path in (*SOURCES, *HEADERS):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    digest.update(_SIZES_C.encode())
    library = folder / f"comanip_models_{digest.hexdigest()[:16]}.so"
    if not library.exists():
        sizes = folder / "sizes.c"
        sizes.write_text(_SIZES_C)
        partial = library.with_suffix(f".{os.getpid()}.tmp")
        command = [cc, *FLAGS, f"-I{PLANT_C}", f"-I{CONTROLLER_C}", *map(str, SOURCES), str(sizes), "-o", str(partial),
                   "-lm"]
        proc = subprocess.run(command, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} failed:\n{proc.stderr}")
        os.replace(partial, library)
    lib = ctypes.CDLL(str(library))
    for name, (restype, argtypes) in _SIGNATURES.items():
        function = getattr(lib, name)
        function.restype, function.argtypes = restype, argtypes
    for which, struct in enumerate(_STRUCTS):
        if lib.cm_test_sizeof(which) != ctypes.sizeof(struct):
            raise RuntimeError(f"ctypes' {struct.__name__} has {ctypes.sizeof(struct)} bytes, C's "
                               f"{lib.cm_test_sizeof(which)}: tests/native_models.py no longer mirrors the C struct")
    return lib


class NativeFault(Exception):
    """A C model's fault: ``fault`` its name ('diverged', 'parameter', ...), str() the message in ``why``."""

    def __init__(self, fault, message):
        super().__init__(message)
        self.fault = fault


def _check(code, why):
    if code != 0:
        raise NativeFault(FAULT_NAMES[code] if 0 <= code < len(FAULT_NAMES) else f"code {code}",
                          why.text.decode("utf-8"))


def repr_c(lib, x):
    """cm_repr(x)."""
    buf = ctypes.create_string_buffer(64)
    return lib.cm_repr(buf, len(buf), x).decode()


def repr_int_c(lib, n):
    buf = ctypes.create_string_buffer(64)
    return lib.cm_repr_int(buf, len(buf), n).decode()


def format_g_c(lib, x, precision):
    """cm_format_g(x, precision): Python's format(x, f'.{precision}g')."""
    buf = ctypes.create_string_buffer(64)
    return lib.cm_format_g(buf, len(buf), x, precision).decode()


def require_multiple_of_step_c(lib, name, value, h):
    """cm_require_multiple_of_step: the number of steps (an int), or NativeFault."""
    n, why = D(), Message()
    _check(lib.cm_require_multiple_of_step(name.encode(), value, h, ctypes.byref(n), ctypes.byref(why)), why)
    return int(n.value)


class NativePlant:
    """``plant/c/arm_plant.c`` with ArmPlant's methods, from Plant parameter values as ``make_plant`` takes them."""

    def __init__(self, lib, values=None):
        v = merged(PLANT_PARAMETERS, values or {}, "Plant")
        self.lib = lib
        self.c = ArmPlantState()
        params = PlantParams(**{name: v[name] for name, _ in PlantParams._fields_ if name not in ("m_t", "m_m")})
        for k in range(MASS_POINTS):
            params.m_t[k], params.m_m[k] = v[f"m_t{k}"], v[f"m_m{k}"]
        why = Message()
        _check(lib.cm_arm_plant_init(ctypes.byref(self.c), ctypes.byref(params), ctypes.byref(why)), why)

    def reset(self):
        self.lib.cm_arm_plant_reset(ctypes.byref(self.c))

    def set_state(self, th1, th2, dth1, dth2):
        self.lib.cm_arm_plant_set_state(ctypes.byref(self.c), th1, th2, dth1, dth2)

    @property
    def state(self):
        return (self.c.th1, self.c.th2, self.c.dth1, self.c.dth2)

    @property
    def constants(self):
        """ArmPlant.constants: l1, l2, M11, M22, k, l1^2, l2^2, l1 l2."""
        c = self.c
        return (c.l1, c.l2, c.m11, c.m22, c.k, c.l11, c.l22, c.l12)

    def position(self):
        return (self.c.x, self.c.y)

    def velocity(self):
        return (self.c.vx, self.c.vy)

    @property
    def exerted(self):
        return (self.c.outputs[7], self.c.outputs[8]) if self.c.has_outputs else (0.0, 0.0)

    def mass(self, t):
        m, why = D(), Message()
        _check(self.lib.cm_arm_plant_mass(ctypes.byref(self.c), t, ctypes.byref(m), ctypes.byref(why)), why)
        return m.value

    def outputs(self, t):
        out = (D * 9)()
        self.lib.cm_arm_plant_outputs(ctypes.byref(self.c), t, out)
        return tuple(out)

    def step(self, t, h, tau1, tau2, fx, fy):
        out, why = (D * 9)(), Message()
        _check(self.lib.cm_arm_plant_step(ctypes.byref(self.c), t, h, tau1, tau2, fx, fy, out, ctypes.byref(why)), why)
        return tuple(out)


class NativeHuman:
    """``plant/c/human.c`` with HumanOperator's methods, from Human parameter values as ``make_human`` takes them."""

    def __init__(self, lib, values=None, h=1e-4, t_start=0.0):
        self.lib = lib
        self.c = HumanState()
        why = Message()
        _check(lib.cm_human_init(ctypes.byref(self.c), ctypes.byref(self._params(values)), h, t_start,
                                 ctypes.byref(why)), why)

    @staticmethod
    def _params(values):
        v = merged(HUMAN_PARAMETERS, values or {}, "Human")
        return HumanParams(**{name: v[name] for name, _ in HumanParams._fields_})

    def retune(self, values, h):
        """The Human FMU's fresh core for new values or another step h [s], keeping zx, zy and origin."""
        why = Message()
        _check(self.lib.cm_human_retune(ctypes.byref(self.c), ctypes.byref(self._params(values)), h,
                                        ctypes.byref(why)), why)

    def reset(self):
        self.lib.cm_human_reset(ctypes.byref(self.c))

    @property
    def h(self):
        return self.c.h

    @property
    def t_start(self):
        return self.c.t_start

    @property
    def constants(self):
        """HumanOperator.constants: dx_d, dy_d, t_start, t_move, D, (1 - a)(K - D), a, F_max."""
        c = self.c
        return (c.params.dx_d, c.params.dy_d, c.t_start, c.params.t_move, c.D, c.g, c.a, c.params.F_max)

    @property
    def zx(self):
        return self.c.zx

    @property
    def zy(self):
        return self.c.zy

    @property
    def origin(self):
        return (self.c.origin_x, self.c.origin_y) if self.c.has_origin else None

    def step(self, t, x, y):
        out = (D * 4)()
        self.lib.cm_human_step(ctypes.byref(self.c), t, x, y, out)
        return tuple(out)


class NativeController:
    """``controller/c/controller.c`` with EstimateScaleController's methods, from Controller parameter values as
    ``make_controller`` takes them (``retune`` takes values too, as the FMU's controller_params(...) does)."""

    def __init__(self, lib, values=None, t_start=0.0):
        self.lib = lib
        self.c = ControllerState()
        why = Message()
        _check(lib.cm_controller_init(ctypes.byref(self.c), ctypes.byref(self._params(values)), t_start,
                                      ctypes.byref(why)), why)

    @staticmethod
    def _params(values):
        v = merged(CONTROLLER_PARAMETERS, values or {}, "Controller")
        params = ControllerParams(**{name: v[name] for name, _ in ControllerParams._fields_ if name != "K"})
        for i in range(MAX_P + 1):
            params.K[i] = v[f"K_{i}"]
        return params

    def retune(self, values):
        why = Message()
        _check(self.lib.cm_controller_retune(ctypes.byref(self.c), ctypes.byref(self._params(values)),
                                             ctypes.byref(why)), why)

    def reset(self):
        self.lib.cm_controller_reset(ctypes.byref(self.c))

    @property
    def constants(self):
        """EstimateScaleController.constants: l1, l2, M11, M22, k, h, t_start, baseline, N_T, N_T0, D^, M_min, K_0,
        K_1 (p = 1; else None), Psi, the estimate's and the torque's bounds, first_sample stale."""
        c = self.c
        return (c.l1, c.l2, c.m11, c.m22, c.k, c.h, c.t_start, bool(c.baseline), int(c.n_T), int(c.n_T0), c.D,
                c.M_min, c.gains[0], c.gains[1] if c.p == 1 else None, c.psi, c.f_bound, c.tau_bound, bool(c.stale))

    @property
    def eta(self):
        """(est_x.eta, est_y.eta) as lists."""
        p = self.c.p
        return list(self.c.eta_x[:p]), list(self.c.eta_y[:p])

    @property
    def prev_dq(self):
        return (self.c.prev_dq1, self.c.prev_dq2) if self.c.has_prev else None

    @property
    def hold(self):
        return (self.c.hold_x, self.c.hold_y)

    @property
    def sent(self):
        n = self.c.n_sent
        return list(self.c.sent_x[:n]), list(self.c.sent_y[:n])

    def step(self, t, q1, q2, dq1, dq2):
        out, why = (D * 7)(), Message()
        _check(self.lib.cm_controller_step(ctypes.byref(self.c), t, q1, q2, dq1, dq2, out, ctypes.byref(why)), why)
        return tuple(out)
