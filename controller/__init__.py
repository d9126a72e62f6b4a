"""The estimate/scale controller (eqs. 7, 11-13, 27, 31); FMU-side: standard library and ``plant`` only.

``controller.design`` holds the LMI analysis and synthesis (numpy, scipy, cvxpy)
and is never imported by FMU code.
"""

from . import interface, parameters
from .controller import MODE_BASELINE, MODE_ES, ControllerFault, ControllerParams, EstimateScaleController
from .estimator import IntegratorChainEstimator, psi

__all__ = [
    "interface",
    "parameters",
    "ControllerFault",
    "ControllerParams",
    "EstimateScaleController",
    "IntegratorChainEstimator",
    "MODE_BASELINE",
    "MODE_ES",
    "psi",
]
