"""Human FMU: the operator emulated per axis as F_H = sat(H(s) (x_d - x)) (paper Section V).

H(s) = K (T_z s + 1)/(T_p s + 1), discretised exactly for an input held over
the step; x_d is a minimum-jerk move from the load's first sampled position.
The model is ``plant.human`` (bundled in resources); this file is only its FMI face.
"""

import copy
import importlib.util
import os

from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

_HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "comanip_fmu_support_human", os.path.join(_HERE, "comanip_fmu_support.py")
)
support = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(support)
plant = support.load_private(os.path.join(_HERE, "comanip_private"), ("plant",))["plant"]

INPUTS = {
    "x": ("m", "load position seen by the operator, x"),
    "y": ("m", "load position seen by the operator, y"),
}
OUTPUTS = {
    "F_H_x": ("N", "human force on the load, x (held over the step)"),
    "F_H_y": ("N", "human force on the load, y (held over the step)"),
    "x_d": ("m", "operator's desired load position, x"),
    "y_d": ("m", "operator's desired load position, y"),
}
TUNABLE = ("dx_d", "dy_d", "F_max")  # the operator may change the goal or the effort during a run


class ComanipHuman(Fmi2Slave):
    author = "comanip"
    description = "Human operator: lead-lag position controller with force saturation and a minimum-jerk goal"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-4)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        support.forget_module(__name__)
        for name, (default, unit, text) in plant.parameters.HUMAN_PARAMETERS.items():
            setattr(self, name, default)
            tunable = name in TUNABLE
            support.declare(self, name, "parameter", "tunable" if tunable else "fixed", unit, text,
                            setter=self._tunable_setter(name) if tunable else None)
        for name, (unit, text) in INPUTS.items():
            setattr(self, name, 0.0)
            support.declare(self, name, "input", "continuous", unit, text)
        for name, (unit, text) in OUTPUTS.items():
            setattr(self, name, 0.0)
            support.declare(self, name, "output", "discrete", unit, text)
        self.t_start = 0.0
        self.h = None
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

    def _make(self, h):
        values = {name: getattr(self, name) for name in plant.parameters.HUMAN_PARAMETERS}
        return plant.parameters.make_human(values, h=h, t_start=self.t_start)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.t_start = start_time

    def exit_initialization_mode(self):
        try:
            self.core = self._make(1e-4)
        except plant.ParameterError as exc:
            self.init_error = f"{self.instance_name}: {exc}"
            self.log(self.init_error, Fmi2Status.error)  # comanip's FMI shim returns fmi2Error for this call
        self.changed = False
        self.x_d, self.y_d = self.x, self.y
        self.F_H_x = self.F_H_y = 0.0

    def do_step(self, current_time, step_size):
        if self.init_error is not None:
            self.log(f"not initialised: {self.init_error}", Fmi2Status.error)
            return False
        core = self.core
        if step_size != core.h or self.changed:
            try:
                fresh = self._make(step_size)
            except plant.ParameterError as exc:
                self.log(f"{self.instance_name}: at t = {current_time!r} s: {exc}", Fmi2Status.error)
                return False
            fresh.zx, fresh.zy, fresh.origin = core.zx, core.zy, core.origin
            self.core = core = fresh
            self.changed = False
        self.F_H_x, self.F_H_y, self.x_d, self.y_d = core.step(current_time, self.x, self.y)
        return True

    def _get_fmu_state(self):
        return {"vars": super()._get_fmu_state(), "core": copy.deepcopy(self.core), "t_start": self.t_start}

    def _set_fmu_state(self, state):
        super()._set_fmu_state(state["vars"])
        self.core = copy.deepcopy(state["core"])
        self.t_start = state["t_start"]
        self.changed = False
