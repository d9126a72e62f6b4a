"""Human FMU: the operator emulated per axis as F_H = sat(H(s) (x_d - x)) (paper Section V).

H(s) = K (T_z s + 1)/(T_p s + 1), discretised exactly for an input held over
the step; x_d is a minimum-jerk move from the load's first sampled position.
The model is ``plant.human`` (bundled in resources); this file is only its FMI face.
"""

import hashlib
import importlib.util
import math
import os
import sys


def _support():
    """This FMU's own copy of comanip_fmu_support.py, under a name of its own (that module says why): loaded by
    path once per process and FMU copy (its folder and build stamp), shared by all its instances."""
    here = os.path.dirname(os.path.realpath(__file__))
    try:
        with open(os.path.join(here, "comanip_build.json"), "rb") as fh:
            stamp = fh.read()
    except OSError:  # the script in the source tree
        stamp = b""
    name = "_comanip_support_" + hashlib.sha256(here.encode("utf-8", "surrogateescape") + stamp).hexdigest()[:16]
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, os.path.join(here, "comanip_fmu_support.py"))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[name] = module
    return sys.modules[name]


support = _support()
(plant,) = support.load_private(__file__, "plant")

# the FMU's FMI face, pythonfmu's Fmi2Slave or pythonfmu3's Fmi3Slave under comanip's rules (by the FMU's FMI
# version: comanip_fmu_support.FMI_VERSION); pythonfmu3 finds the model class by "class <Name>(Fmi3Slave):"
Fmi3Slave = support.ComanipSlave


class ComanipHuman(Fmi3Slave):
    description = "Human operator: lead-lag position controller with force saturation and a minimum-jerk goal"
    PARAMETERS = plant.parameters.HUMAN_PARAMETERS
    RANGES = plant.parameters.HUMAN_RANGES
    TUNABLE = ("dx_d", "dy_d", "F_max")  # the operator may change the goal or the effort during a run
    INPUTS = plant.interface.HUMAN_INPUTS
    # the load where the paper's arm starts (plant.integrator.PAPER_Q0), so the FMU runs alone with its defaults
    INPUT_STARTS = dict(zip(("x", "y"), plant.forward_kinematics(plant.PAPER_ARM, *plant.PAPER_Q0)))
    OUTPUTS = plant.interface.HUMAN_OUTPUTS
    INIT_ERRORS = (plant.ParameterError,)

    def _make(self, h):
        return plant.parameters.make_human(self.parameter_values(), h=h, t_start=self.t_start)

    def initialise(self):
        self.x_d, self.y_d = self.x, self.y  # until the first step: the load where it is
        self.F_H_x = self.F_H_y = 0.0
        self.core = self._make(support.time_grid.MACRO_STEP)  # until the first step gives h

    def step_outputs(self, current_time, step_size, x, y):
        core = self.core
        if self.changed or (step_size != core.h and abs(step_size - core.h) > support.STEP_RTOL * core.h):
            # retuned, or another step
            try:
                fresh = self._make(step_size)
            except plant.ParameterError as exc:
                self.error(f"at t = {current_time!r} s: {exc}", exc.fault)
                return None
            fresh.zx, fresh.zy, fresh.origin = core.zx, core.zy, core.origin
            self.core = core = fresh
            self.changed = False
        if not math.isfinite(x + y) and not (math.isfinite(x) and math.isfinite(y)):  # one test when both are
            self.error(f"non-finite input at t = {current_time!r} s: x = {x!r}, y = {y!r}", support.faults.FAULT_INPUT)
            return None
        return core.step(current_time, x, y)  # the core's outputs, in HUMAN_OUTPUTS' order (the FMU's)


# one class object for every instance of this FMU copy (comanip_fmu_support.model_class says why)
ComanipHuman = support.model_class(ComanipHuman, globals(), locals())
