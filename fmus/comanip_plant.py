"""Plant FMU: the two-link arm carrying the load of time-varying mass (eqs. 6, 32-35).

Inputs tau1, tau2 [N m] and F_H_x, F_H_y [N] are held over each step (zero-order
hold); outputs are the state and the load position at the end of the step.
The physics is ``plant`` (bundled in resources); this file is only its FMI face.
"""

import copy
import importlib.util
import os

from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

_HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "comanip_fmu_support_plant", os.path.join(_HERE, "comanip_fmu_support.py")
)
support = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(support)
plant = support.load_private(os.path.join(_HERE, "comanip_private"), ("plant",))["plant"]

INPUTS = {
    "tau1": ("N.m", "generalised torque on the absolute angle theta1"),
    "tau2": ("N.m", "generalised torque on the absolute angle theta2"),
    "F_H_x": ("N", "human force on the load, x component"),
    "F_H_y": ("N", "human force on the load, y component"),
}
OUTPUTS = {
    "q1": ("rad", "absolute angle theta1 of link 1"),
    "q2": ("rad", "absolute angle theta2 of link 2 from the x-axis"),
    "dq1": ("rad/s", "angular velocity of link 1"),
    "dq2": ("rad/s", "angular velocity of link 2"),
    "x": ("m", "load position, x"),
    "y": ("m", "load position, y"),
    "m_load": ("kg", "true load mass m(t) (ground truth for logging only; no controller may read it)"),
}


class ComanipPlant(Fmi2Slave):
    author = "comanip"
    description = "Two-link planar arm with a point load of unknown, time-varying mass (co-manipulation plant)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-4)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        support.forget_module(__name__)
        for name, (default, unit, text) in plant.parameters.PLANT_PARAMETERS.items():
            setattr(self, name, default)
            support.declare(self, name, "parameter", "fixed", unit, text, integer=isinstance(default, int))
        for name, (unit, text) in INPUTS.items():
            setattr(self, name, 0.0)
            support.declare(self, name, "input", "continuous", unit, text)
        for name, (unit, text) in OUTPUTS.items():
            setattr(self, name, 0.0)
            support.declare(self, name, "output", "continuous", unit, text)
        self.t_start = 0.0
        self.core = None
        self.init_error = None
        self._initialise()

    get_real = support.fast_get_real
    set_real = support.fast_set_real

    def to_xml(self, model_options=None):
        return support.add_unit_definitions(super().to_xml(model_options or {}), self)

    def _values(self):
        return {name: getattr(self, name) for name in plant.parameters.PLANT_PARAMETERS}

    def _initialise(self):
        self.core = plant.parameters.make_plant(self._values())
        self._publish(self.t_start)

    def _publish(self, t):
        self.q1, self.q2, self.dq1, self.dq2 = self.core.state
        self.x, self.y = self.core.position()
        self.m_load = self.core.mass(t)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.t_start = start_time

    def exit_initialization_mode(self):
        try:
            self._initialise()
        except plant.ParameterError as exc:
            self.init_error = f"{self.instance_name}: {exc}"
            self.log(self.init_error, Fmi2Status.error)  # comanip's FMI shim returns fmi2Error for this call

    def do_step(self, current_time, step_size):
        if self.init_error is not None:
            self.log(f"not initialised: {self.init_error}", Fmi2Status.error)
            return False
        try:
            self.core.step(current_time, step_size, self.tau1, self.tau2, self.F_H_x, self.F_H_y)
        except ArithmeticError as exc:  # PlantDiverged, ZeroDivisionError
            self.log(f"{self.instance_name}: step at t = {current_time!r} s failed: {exc}", Fmi2Status.error)
            return False
        self._publish(current_time + step_size)
        return True

    def _get_fmu_state(self):
        return {"vars": super()._get_fmu_state(), "core": copy.deepcopy(self.core), "t_start": self.t_start}

    def _set_fmu_state(self, state):
        super()._set_fmu_state(state["vars"])
        self.core = copy.deepcopy(state["core"])
        self.t_start = state["t_start"]
