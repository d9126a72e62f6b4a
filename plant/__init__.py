"""The physical world the controller acts on: two-link arm with a point load, mass laws, human operator.

Standard library only: this package runs inside the FMUs.
"""

from . import interface, parameters
from .arm import PAPER_ARM, ArmParams, forward_dynamics, forward_kinematics, jacobian
from .human import HumanOperator, HumanParams, minimum_jerk
from .integrator import PAPER_Q0, ArmPlant, PlantDiverged
from .mass_laws import PAPER_MASS, ConstantMass, ExponentialMass, PiecewiseLinearMass, SquareWaveMass
from .validation import ParameterError, SingularJacobianError

__all__ = [
    "interface",
    "parameters",
    "ArmParams",
    "ArmPlant",
    "ConstantMass",
    "ExponentialMass",
    "HumanOperator",
    "HumanParams",
    "PAPER_ARM",
    "PAPER_MASS",
    "PAPER_Q0",
    "ParameterError",
    "PiecewiseLinearMass",
    "PlantDiverged",
    "SingularJacobianError",
    "SquareWaveMass",
    "forward_dynamics",
    "forward_kinematics",
    "jacobian",
    "minimum_jerk",
]
