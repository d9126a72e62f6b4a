"""Parameter rules of the whole system, in one place.

Every rule the plant, the human model and the controller impose on their
parameters lives here, so the numerical core, the FMUs and the command line
report a bad value with the same one-line message: the parameter's name, the
value given and the allowed range.  A parameter's own range is its row in
``ranges.RANGES`` (``require``); the rules that tie parameters together
(T0 < T, M_max >= M_min, the gains) are the ``check_*`` functions below.
Standard library only (runs inside FMUs).
"""

import math

from . import ranges
from .errors import Error
from .faults import FAULT_DIVERGED, FAULT_PARAMETER
from .time_grid import STEP_RTOL

__all__ = [
    "ParameterError",
    "SingularJacobianError",
    "require",
    "require_finite",
    "require_positive",
    "require_nonnegative",
    "require_integer",
    "require_multiple_of_step",
    "check_arm",
    "check_mass_range",
    "check_step",
    "check_cycle",
    "check_schedule",
    "check_gains",
    "check_human",
]


class ParameterError(Error, ValueError):
    """A parameter outside its allowed range; the message names it ('parameter NAME = VALUE ...')."""

    fault = FAULT_PARAMETER

    def __init__(self, name, value, allowed):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"parameter {name} = {value!r} is out of range: allowed {allowed}")

    @staticmethod
    def name_in(message):
        """The parameter a ParameterError's message (as an FMU logs it, after any prefix) names, or None."""
        at = message.find("parameter ")
        while at >= 0:
            name, eq, _ = message[at + len("parameter "):].partition(" = ")
            if eq and name and all(c.isalnum() or c in "_." for c in name):
                return name
            at = message.find("parameter ", at + 1)
        return None


class SingularJacobianError(Error, ArithmeticError):
    """J(q) is singular (Assumption 1 of the paper is violated)."""

    fault = FAULT_DIVERGED


def require_finite(name, value):
    """Reject NaN and infinities; return the value as float."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a finite real number") from None
    if not math.isfinite(v):
        raise ParameterError(name, value, "a finite real number")
    return v


def require_positive(name, value):
    v = require_finite(name, value)
    if not v > 0.0:
        raise ParameterError(name, value, "> 0")
    return v


def require_nonnegative(name, value):
    v = require_finite(name, value)
    if not v >= 0.0:
        raise ParameterError(name, value, ">= 0")
    return v


def require_integer(name, value, minimum, maximum=None):
    """An integer in [minimum, maximum] (maximum None: unbounded; a float with an integral value is accepted)."""
    allowed = f"an integer >= {minimum}" if maximum is None else f"an integer in [{minimum}, {maximum}]"
    if isinstance(value, bool):
        raise ParameterError(name, value, allowed)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, allowed) from None
    if not math.isfinite(v) or v != int(v) or int(v) < minimum or (maximum is not None and int(v) > maximum):
        raise ParameterError(name, value, allowed)
    return int(v)


def require(component, name, value, label=None):
    """``value`` of ``component``'s parameter ``name`` checked with its row's rule (``ranges.RANGES``); returns it
    (a float, or an int for an integer).  ``label``: the name the message gives (default ``name``)."""
    r = ranges.row(component, name)
    label = label or name
    if r.rule == ranges.INTEGER:
        return require_integer(label, value, r.low, r.high)
    return _SINGLE[r.rule](label, value)


_SINGLE = {ranges.POSITIVE: require_positive, ranges.NONNEGATIVE: require_nonnegative, ranges.FINITE: require_finite}


def require_multiple_of_step(name, value, h):
    """``value`` must be a whole number (>= 1) of macro steps ``h``; returns that number."""
    ratio = value / h
    if not math.isfinite(ratio):  # 1e308 / 1e-4: round() would raise OverflowError, which names no parameter
        raise ParameterError(name, value, f"a whole multiple of the macro step h = {h!r} s (a finite number of steps)")
    n = round(ratio)
    if n < 1 or abs(n * h - value) > STEP_RTOL * max(abs(value), h):  # the time grid's whole-step tolerance
        raise ParameterError(name, value, f"a whole multiple of the macro step h = {h!r} s")
    return n


def check_step(h):
    """Macro step h [s] > 0."""
    return require_positive("h", h)


def check_arm(l1, l2, m1, m2, J1, J2, prefix=""):
    """Link lengths [m], masses [kg] and inertias [kg m^2], each by its row (``ranges.ARM_NAMES``: > 0)."""
    for name, value in zip(ranges.ARM_NAMES, (l1, l2, m1, m2, J1, J2)):
        require("Plant", name, value, prefix + name)


def check_mass_range(M_min, M_max):
    """0 < M_min <= M_max [kg]."""
    lo = require("Controller", "M_min", M_min)
    hi = require_finite("M_max", M_max)
    if not hi >= lo:
        raise ParameterError("M_max", M_max, f">= M_min = {M_min!r}")
    return lo, hi


def check_cycle(T, T0, Phi):
    """0 < T0 < T [s]; Phi >= 0.  Returns (T, T0, Phi) as floats."""
    T = require("Controller", "T", T)
    T0 = require("Controller", "T0", T0)
    if not T0 < T:
        raise ParameterError("T0", T0, f"0 < T0 < T = {T!r} s")
    return T, T0, require("Controller", "Phi", Phi)


def check_schedule(T, T0, Phi, h):
    """The cycle of :func:`check_cycle` with T and T0 whole multiples of h.  Returns (N_T, N_T0) in steps."""
    h = check_step(h)
    T, T0, _ = check_cycle(T, T0, Phi)
    n_T = require_multiple_of_step("T", T, h)
    n_T0 = require_multiple_of_step("T0", T0, h)
    return n_T, n_T0


def check_gains(gains, M_min, M_max):
    """Gains K_0..K_p of eq. 11 (one list, length p + 1, p >= 1).

    K_i >= 0 for i < p, and m + K_p > 0 for every m in [M_min, M_max], i.e.
    M_min + K_p > 0 (so that the estimator of eq. 13 is well defined).
    """
    gains = list(gains)
    p = len(gains) - 1
    if p < 1:
        raise ParameterError("p", p, "an integer >= 1 (gains K_0..K_p need at least two values)")
    lo, _hi = check_mass_range(M_min, M_max)
    for i, k in enumerate(gains[:-1]):
        v = require_finite(f"K_{i}", k)
        if v < 0.0:
            raise ParameterError(f"K_{i}", k, ">= 0 (K_i >= 0 for i < p)")
    kp = require_finite(f"K_{p}", gains[-1])
    if not lo + kp > 0.0:
        raise ParameterError(f"K_{p}", gains[-1], f"> -M_min = {-lo!r} (m + K_p > 0 for all m in [M_min, M_max])")
    if gains[0] == 0.0:
        raise ParameterError("K_0", gains[0], "> 0 (the estimate is K_0 * eta)")
    return [float(k) for k in gains]


def check_human(K, T_z, T_p, F_max, t_move):
    """Human model H(s) = K (T_z s + 1)/(T_p s + 1): K > 0 [N/m], T_z >= 0 [s], T_p > 0 [s],
    saturation F_max > 0 [N], minimum-jerk duration t_move >= 0 [s]."""
    for name, value in (("K", K), ("T_z", T_z), ("T_p", T_p), ("F_max", F_max), ("t_move", t_move)):
        require("Human", name, value)
