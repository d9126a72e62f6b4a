"""Flat parameter tables of the Plant and Human components and the factories that read them.

The names are the FMU parameter names and the SSP parameter names; the defaults
are the paper scenario (Section V).  The FMU scripts, the SSP writer and the
in-process closed loop all build their components from these tables.
Each entry: name -> (default, unit, description).
"""

import math

from .arm import ArmParams
from .human import HumanOperator, HumanParams
from .integrator import MAX_SUBSTEPS, ArmPlant
from .mass_laws import ExponentialMass, PiecewiseLinearMass, SquareWaveMass
from .time_grid import MACRO_STEP
from .validation import ParameterError, require_integer, require_nonnegative, require_positive

__all__ = ["ARM_PARAMETERS", "PLANT_PARAMETERS", "MASS_LAWS", "MAX_MASS_POINTS", "mass_law_of",
           "HUMAN_PARAMETERS", "ARM_RANGES", "PLANT_RANGES", "HUMAN_RANGES",
           "MAX_SUBSTEPS", "make_arm", "make_plant", "make_human", "merged"]

MASS_LAWS = ("exponential", "square", "table")  # Plant.m_law = the index of the law
MAX_MASS_POINTS = 8  # breakpoints of the table law (m_t0..m_t7, m_m0..m_m7)

ARM_PARAMETERS = {
    "l1": (0.6, "m", "length of link 1"),
    "l2": (0.6, "m", "length of link 2"),
    "m1": (2.0, "kg", "mass of link 1"),
    "m2": (2.0, "kg", "mass of link 2"),
    "J1": (0.06, "kg.m2", "moment of inertia of link 1 about its centre of mass"),
    "J2": (0.06, "kg.m2", "moment of inertia of link 2 about its centre of mass"),
}

PLANT_PARAMETERS = dict(
    ARM_PARAMETERS,
    q1_0=(math.pi / 6.0, "rad", "initial absolute angle of link 1 (arm at rest)"),
    q2_0=(2.0 * math.pi / 3.0, "rad", "initial absolute angle of link 2 from the x-axis (arm at rest)"),
    m_final=(10.0, "kg", "load mass law m(t) = m_final + m_delta*exp(-t/m_tau): final mass"),
    m_delta=(40.0, "kg", "load mass law: initial excess mass (0 gives a constant mass)"),
    m_tau=(2.0, "s", "load mass law: time constant"),
    m_law=(0, "1", "load mass law: 0 exponential (m_final, m_delta, m_tau), 1 square wave (m_a, m_b, m_period, "
           "m_start), 2 piecewise-linear table (m_points breakpoints m_t0:m_m0, ...)"),
    m_a=(50.0, "kg", "square wave: the mass before m_start and over the first half of each period"),
    m_b=(10.0, "kg", "square wave: the mass over the second half of each period"),
    m_period=(1.0, "s", "square wave: its period"),
    m_start=(0.0, "s", "square wave: when its first period begins"),
    m_points=(2, "1", "table: the number of breakpoints used, m_t0:m_m0 .. (constant beyond its ends)"),
    **{f"m_t{k}": (float(k), "s", f"table: time of breakpoint {k} (strictly increasing over those used)")
       for k in range(MAX_MASS_POINTS)},
    **{f"m_m{k}": (50.0 if k == 0 else 10.0, "kg", f"table: mass at breakpoint {k}") for k in range(MAX_MASS_POINTS)},
    substeps=(1, "1", "fourth-order Runge-Kutta steps per macro step (zero-order-hold inputs)"),
)

HUMAN_PARAMETERS = {
    "K": (500.0, "N/m", "gain of the human position controller H(s) = K(T_z s+1)/(T_p s+1)"),
    "T_z": (1.0, "s", "zero time constant of H(s)"),
    "T_p": (0.1, "s", "pole time constant of H(s) (first-order filter above ~6 Hz)"),
    "F_max": (100.0, "N", "saturation of the human force per axis"),
    "dx_d": (0.2, "m", "target offset in x from the load's position at t = 0"),
    "dy_d": (-0.2, "m", "target offset in y from the load's position at t = 0"),
    "t_move": (0.6, "s", "duration of the minimum-jerk move to the target (0: a step)"),
}


# [min, max] of the parameters whose range does not depend on another parameter (FMI min/max;
# None: unbounded).  The validation rules (validation.py) are the authority; a strict "> 0" is
# declared min 0.  tests/test_parameter_ranges.py checks that both agree.
ARM_RANGES = {name: (0.0, None) for name in ARM_PARAMETERS}
PLANT_RANGES = dict(ARM_RANGES, m_final=(0.0, None), m_tau=(0.0, None), m_law=(0, len(MASS_LAWS) - 1),
                    m_a=(0.0, None), m_b=(0.0, None), m_period=(0.0, None), m_points=(1, MAX_MASS_POINTS),
                    **{f"m_t{k}": (0.0, None) for k in range(MAX_MASS_POINTS)},
                    **{f"m_m{k}": (0.0, None) for k in range(MAX_MASS_POINTS)}, substeps=(1, MAX_SUBSTEPS))
HUMAN_RANGES = {"K": (0.0, None), "T_z": (0.0, None), "T_p": (0.0, None), "F_max": (0.0, None), "t_move": (0.0, None)}


def merged(table, values, component):
    """Defaults of ``table`` overridden by ``values``; unknown names are a ParameterError."""
    out = {name: spec[0] for name, spec in table.items()}
    for name, value in values.items():
        if name not in table:
            raise ParameterError(f"{component}.{name}", value, "one of " + ", ".join(table))
        out[name] = value
    return out


def make_arm(v):
    return ArmParams(v["l1"], v["l2"], v["m1"], v["m2"], v["J1"], v["J2"])


def mass_law_of(v):
    """The load's mass law m(t) that Plant parameter values ``v`` (every name) select by ``m_law``.

    Every law's parameters are checked, whichever is selected (each has a valid default): the exponential's, then
    m_law, the square wave's, the table's (every breakpoint's t >= 0 and m > 0, the times of the m_points used
    strictly increasing).  plant/c/arm_plant.c checks the same in the same order.
    """
    exponential = ExponentialMass(v["m_final"], v["m_delta"], v["m_tau"])
    law = require_integer("m_law", v["m_law"], 0, len(MASS_LAWS) - 1)
    square = SquareWaveMass(v["m_a"], v["m_b"], v["m_period"], v["m_start"])
    n = require_integer("m_points", v["m_points"], 1, MAX_MASS_POINTS)
    times, masses = [], []
    for k in range(MAX_MASS_POINTS):
        t = require_nonnegative(f"m_t{k}", v[f"m_t{k}"])
        m = require_positive(f"m_m{k}", v[f"m_m{k}"])
        if 0 < k < n and not t > times[-1]:
            raise ParameterError(f"m_t{k}", v[f"m_t{k}"], f"> m_t{k - 1} = {times[-1]!r} (strictly increasing times)")
        times.append(t)
        masses.append(m)
    if law == 0:
        return exponential
    if law == 1:
        return square
    return PiecewiseLinearMass(times[:n], masses[:n])


def make_plant(values=None):
    """ArmPlant from Plant parameter values (defaults: paper scenario)."""
    v = merged(PLANT_PARAMETERS, values or {}, "Plant")
    return ArmPlant(
        arm=make_arm(v),
        mass_law=mass_law_of(v),
        q0=(v["q1_0"], v["q2_0"]),
        substeps=v["substeps"],
    )


def make_human(values=None, h=MACRO_STEP, t_start=0.0):
    """HumanOperator from Human parameter values, sampled at h [s]."""
    v = merged(HUMAN_PARAMETERS, values or {}, "Human")
    params = HumanParams(v["K"], v["T_z"], v["T_p"], v["F_max"], v["dx_d"], v["dy_d"], v["t_move"])
    return HumanOperator(params, h=h, t_start=t_start)
