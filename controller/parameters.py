"""Flat parameter table of the Controller component and its factory.

Names are the FMU/SSP parameter names, defaults the paper scenario.  The gains
K_0..K_5 exist as variables; those above K_p are ignored.
Each entry: name -> (default, unit, description).
"""

from plant.parameters import ARM_PARAMETERS, make_arm, merged
from plant.validation import ParameterError, require_integer

from .controller import ControllerParams, EstimateScaleController

__all__ = ["CONTROLLER_PARAMETERS", "MAX_P", "controller_params", "make_controller"]

MAX_P = 5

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
    h=(1e-4, "s", "macro step at which the controller samples (fixed)"),
    mode=(1, "1", "0: compensation only (H + LC), 1: estimate/scale (E/S)"),
)


def controller_params(values=None):
    """Validated ControllerParams from Controller parameter values."""
    v = merged(CONTROLLER_PARAMETERS, values or {}, "Controller")
    p = require_integer("p", v["p"], 1)
    if p > MAX_P:
        raise ParameterError("p", v["p"], f"an integer in [1, {MAX_P}]")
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
    )


def make_controller(values=None, t_start=0.0):
    return EstimateScaleController(controller_params(values), t_start=t_start)
