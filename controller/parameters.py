"""Flat parameter table of the Controller component and its factory.

Names are the FMU/SSP parameter names, defaults the paper scenario.  The gains
K_0..K_5 exist as variables; those above K_p are ignored.
Each entry: name -> (default, unit, description).
"""

from ..plant.parameters import ARM_PARAMETERS, make_arm, merged
from ..plant.time_grid import MACRO_STEP
from ..plant.validation import require_integer
from .controller import FIRST_SAMPLE_SKIP, MAX_DELAY_STEPS, ControllerParams, EstimateScaleController

__all__ = ["CONTROLLER_PARAMETERS", "CONTROLLER_RANGES", "HOST_PARAMETERS", "MAX_P", "DEFAULT_DELAY_STEPS",
           "controller_params", "make_controller", "split_parameters"]

MAX_P = 5
# Jacobi-like hosts (libcosim, ecos, Simulink's FMU block, OMSimulator) apply the output one step
# later than a Gauss-Seidel master; with the paper's gains this setting is stable for host delays
# of 0, 1 and 2 steps over [10, 50] kg (docs/importing-the-controller-fmu.md).
DEFAULT_DELAY_STEPS = 1

_GAIN_DEFAULTS = (1e5, -5.0, 0.0, 0.0, 0.0, 0.0)
_GAIN_UNITS = ("N/m", "N.s/m", "N.s2/m", "N.s3/m", "N.s4/m", "N.s5/m")

CONTROLLER_PARAMETERS = dict(
    {name: (d, u, "nominal arm model: " + text) for name, (d, u, text) in ARM_PARAMETERS.items()},
    p=(1, "1", "number of integrators per axis in the estimator (1..5)"),
    **{
        f"K_{i}": (_GAIN_DEFAULTS[i], _GAIN_UNITS[i], f"estimator gain K_{i} on eta^({i}), both axes (eq. 11)")
        for i in range(MAX_P + 1)
    },
    T=(0.01, "s", "cycle period of the estimate/amplify schedule (eq. 27)"),
    T0=(0.005, "s", "estimation window at the start of each cycle"),
    Phi=(3.0, "1", "wanted average amplification of the human force"),
    M_min=(10.0, "kg", "smallest load mass the gains must cover"),
    M_max=(50.0, "kg", "largest load mass the gains must cover"),
    h=(MACRO_STEP, "s", "macro step at which the controller samples (fixed)"),
    mode=(1, "1", "0: compensation only (H + LC), 1: estimate/scale (E/S)"),
    delay_steps=(DEFAULT_DELAY_STEPS, "1", "the host's extra delay between this output and the plant, in macro "
                 "steps: 0 Gauss-Seidel with the controller before the plant (comanip run), 1 Jacobi-like hosts "
                 "(libcosim, ecos, Simulink, OMSimulator); compensated by a predictor with M_min"),
    F_H_max=(100.0, "N", "largest human force; an estimate beyond 10 F_H_max, or a torque beyond "
             "10 F_H_max (1 + Psi)(l1 + l2), is a fault (the loop diverged)"),
    first_sample=(FIRST_SAMPLE_SKIP, "1", "what a window's first sample (samples 0 .. delay_steps) applies: 0 skip, "
                  "-K_0 eta only (the stale acceleration skipped); 1 stale, -K_0 eta - K_1 x'' with the stale x'' "
                  "it shows (a literal reading of the paper); docs/stability.md"),
)

# Parameters that describe the host running the FMU, not the scenario: parameter sets (SSV) leave
# them out, and a master that knows its scheme sets them (docs/design.md, "Host delay").
HOST_PARAMETERS = ("delay_steps",)

# [min, max] of the parameters whose range does not depend on another parameter (FMI min/max;
# None: unbounded).  The validation rules (plant/validation.py, controller.py) are the authority:
# a strict "> 0" is declared min 0.  tests/test_parameter_ranges.py checks that both agree.
CONTROLLER_RANGES = {
    **{name: (0.0, None) for name in ("l1", "l2", "m1", "m2", "J1", "J2")},
    "p": (1, MAX_P),
    "K_0": (0.0, None),
    "T": (0.0, None),
    "T0": (0.0, None),
    "Phi": (0.0, None),
    "M_min": (0.0, None),
    "M_max": (0.0, None),
    "h": (0.0, None),
    "mode": (0, 1),
    "delay_steps": (0, MAX_DELAY_STEPS),
    "F_H_max": (0.0, None),
    "first_sample": (0, 1),
}


def controller_params(values=None):
    """Validated ControllerParams from Controller parameter values."""
    v = merged(CONTROLLER_PARAMETERS, values or {}, "Controller")
    p = require_integer("p", v["p"], 1, MAX_P)
    return ControllerParams(
        arm=make_arm(v),
        gains=tuple(v[f"K_{i}"] for i in range(p + 1)),
        T=v["T"],
        T0=v["T0"],
        Phi=v["Phi"],
        M_min=v["M_min"],
        M_max=v["M_max"],
        h=v["h"],
        mode=v["mode"],
        delay_steps=v["delay_steps"],
        F_H_max=v["F_H_max"],
        first_sample=v["first_sample"],
    )


def make_controller(values=None, t_start=0.0):
    return EstimateScaleController(controller_params(values), t_start=t_start)


def split_parameters(parameters):
    """{'Plant.l1': 0.6, ...} -> {'Plant': {'l1': 0.6}, ...}."""
    out = {"Plant": {}, "Human": {}, "Controller": {}}
    for key, value in (parameters or {}).items():
        comp, _, name = key.partition(".")
        if comp not in out or not name:
            raise KeyError(f"unknown parameter {key!r}: expected Plant.*, Human.* or Controller.*")
        out[comp][name] = value
    return out
