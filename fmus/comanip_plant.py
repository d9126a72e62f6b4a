"""Plant FMU: the two-link arm carrying the load of time-varying mass (eqs. 6, 32-35).

Inputs tau1, tau2 [N m] and F_H_x, F_H_y [N] are held over each step (zero-order
hold); outputs are the state and the load position at the end of the step.
The physics is ``plant`` (bundled in resources); this file is only its FMI face.
"""

import hashlib
import importlib.util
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


class ComanipPlant(Fmi3Slave):
    description = "Two-link planar arm with a point load of unknown, time-varying mass (co-manipulation plant)"
    PARAMETERS = plant.parameters.PLANT_PARAMETERS
    RANGES = plant.parameters.PLANT_RANGES
    INPUTS = plant.interface.PLANT_INPUTS
    OUTPUTS = plant.interface.PLANT_OUTPUTS
    OUTPUT_VARIABILITY = "continuous"
    INIT_ERRORS = (plant.ParameterError,)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.initialise()  # the start values of the outputs: the paper scenario's initial state

    def initialise(self):
        self.core = plant.parameters.make_plant(self.parameter_values())
        self._publish(self.t_start)

    def _publish(self, t):
        self.q1, self.q2, self.dq1, self.dq2 = self.core.state
        self.x, self.y = self.core.position()
        self.m_load = self.core.mass(t)
        self.F_load_x, self.F_load_y = self.core.exerted

    def step_outputs(self, current_time, step_size, tau1, tau2, F_H_x, F_H_y):
        try:  # the core's outputs at t + h, in PLANT_OUTPUTS' order (the FMU's)
            return self.core.step(current_time, step_size, tau1, tau2, F_H_x, F_H_y)
        except ArithmeticError as exc:  # PlantDiverged
            self.error(f"step at t = {current_time!r} s failed: {exc}", support.fault_of_exception(exc))
            return None


# one class object for every instance of this FMU copy (comanip_fmu_support.model_class says why)
ComanipPlant = support.model_class(ComanipPlant, globals(), locals())
