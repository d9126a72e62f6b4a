"""Controller FMU: the sampled estimate/scale controller (eqs. 7, 11-13, 27, 31).

Samples q, q' at each communication point, forms q'' by backward difference,
and outputs the torques held over the step, the held estimate F_hat, the robot's
Cartesian force F_R (tau_lin excluded) and the phase (0 estimate, 1 amplify).
The law is ``controller`` (bundled in resources); this file is only its FMI face.
"""

import copy
import importlib.util
import os

from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

_HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "comanip_fmu_support_controller", os.path.join(_HERE, "comanip_fmu_support.py")
)
support = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(support)
_private = support.load_private(os.path.join(_HERE, "comanip_private"), ("plant", "controller"))
plant, controller = _private["plant"], _private["controller"]

INPUTS = {
    "q1": ("rad", "measured absolute angle theta1"),
    "q2": ("rad", "measured absolute angle theta2"),
    "dq1": ("rad/s", "measured angular velocity of link 1"),
    "dq2": ("rad/s", "measured angular velocity of link 2"),
}
OUTPUTS = {
    "tau1": ("N.m", "commanded generalised torque on theta1 (tau_lin + J^T F_R)"),
    "tau2": ("N.m", "commanded generalised torque on theta2 (tau_lin + J^T F_R)"),
    "F_hat_x": ("N", "estimated human force K_0 eta, x (held through amplification)"),
    "F_hat_y": ("N", "estimated human force K_0 eta, y (held through amplification)"),
    "F_R_x": ("N", "robot's commanded Cartesian force on the load, x (tau_lin excluded)"),
    "F_R_y": ("N", "robot's commanded Cartesian force on the load, y (tau_lin excluded)"),
    "phase": ("1", "cycle phase: 0 estimation, 1 amplification"),
}
TUNABLE = ("Phi",)  # the wanted amplification may be changed during a run (Psi follows, eq. 31)


class ComanipController(Fmi2Slave):
    author = "comanip"
    description = "Force-sensorless estimate/scale co-manipulation controller (cyclic estimation and amplification)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-4)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        support.forget_module(__name__)
        for name, (default, unit, text) in controller.parameters.CONTROLLER_PARAMETERS.items():
            setattr(self, name, default)
            tunable = name in TUNABLE
            support.declare(self, name, "parameter", "tunable" if tunable else "fixed", unit, text,
                            integer=isinstance(default, int), setter=self._tunable_setter(name) if tunable else None)
        for name, (unit, text) in INPUTS.items():
            setattr(self, name, 0.0)
            support.declare(self, name, "input", "continuous", unit, text)
        for name, (unit, text) in OUTPUTS.items():
            setattr(self, name, 0.0)
            support.declare(self, name, "output", "discrete", unit, text)
        self.t_start = 0.0
        self.core = None
        self.init_error = None
        self.changed = False

    get_real = support.fast_get_real
    set_real = support.fast_set_real

    def to_xml(self, model_options=None):
        return support.add_unit_definitions(super().to_xml(model_options or {}), self)

    def _tunable_setter(self, name):
        def set_value(value):
            setattr(self, name, value)
            self.changed = True

        return set_value

    def _params(self):
        values = {name: getattr(self, name) for name in controller.parameters.CONTROLLER_PARAMETERS}
        return controller.parameters.controller_params(values)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.t_start = start_time

    def exit_initialization_mode(self):
        try:
            self.core = controller.EstimateScaleController(self._params(), t_start=self.t_start)
        except plant.ParameterError as exc:
            self.init_error = f"{self.instance_name}: {exc}"
            self.log(self.init_error, Fmi2Status.error)  # comanip's FMI shim returns fmi2Error for this call
        self.changed = False

    def _retune(self, current_time):
        try:
            params = self._params()
        except plant.ParameterError as exc:
            self.log(f"{self.instance_name}: at t = {current_time!r} s: {exc}", Fmi2Status.error)
            return False
        self.core.params, self.core.psi = params, params.Psi
        self.changed = False
        return True

    def do_step(self, current_time, step_size):
        if self.init_error is not None:
            self.log(f"not initialised: {self.init_error}", Fmi2Status.error)
            return False
        core = self.core
        if abs(step_size - core.params.h) > 1e-12 * core.params.h:
            self.log(f"{self.instance_name}: communication step {step_size!r} s differs from the controller's "
                     f"sampling step h = {core.params.h!r} s (set parameter h)", Fmi2Status.error)
            return False
        if self.changed and not self._retune(current_time):
            return False
        try:
            out = core.step(current_time, self.q1, self.q2, self.dq1, self.dq2)
        except ArithmeticError as exc:  # SingularJacobianError, ControllerFault, ZeroDivisionError
            self.log(f"{self.instance_name}: step at t = {current_time!r} s failed: {exc}", Fmi2Status.error)
            return False
        self.tau1, self.tau2, self.F_hat_x, self.F_hat_y, self.F_R_x, self.F_R_y, self.phase = out
        return True

    def _get_fmu_state(self):
        return {"vars": super()._get_fmu_state(), "core": copy.deepcopy(self.core), "t_start": self.t_start}

    def _set_fmu_state(self, state):
        super()._set_fmu_state(state["vars"])
        self.core = copy.deepcopy(state["core"])
        self.t_start = state["t_start"]
        self.changed = False
