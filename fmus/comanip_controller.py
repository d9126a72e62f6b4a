"""Controller FMU: the sampled estimate/scale controller (eqs. 7, 11-13, 27, 31).

Samples q, q' at each communication point, forms q'' by backward difference,
and outputs the torques held over the step, the held estimate F_hat, the robot's
Cartesian force F_R (tau_lin excluded) and the phase (0 estimate, 1 amplify).
The law is ``controller`` (bundled in resources); this file is only its FMI face.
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
plant, controller = support.load_private(__file__, "plant", "controller")

# the FMU's FMI face, pythonfmu's Fmi2Slave or pythonfmu3's Fmi3Slave under comanip's rules (by the FMU's FMI
# version: comanip_fmu_support.FMI_VERSION); pythonfmu3 finds the model class by "class <Name>(Fmi3Slave):"
Fmi3Slave = support.ComanipSlave


class ComanipController(Fmi3Slave):
    description = "Force-sensorless estimate/scale co-manipulation controller (cyclic estimation and amplification)"
    PARAMETERS = controller.parameters.CONTROLLER_PARAMETERS
    RANGES = controller.parameters.CONTROLLER_RANGES
    TUNABLE = ("Phi",)  # the wanted amplification may change during a run (Psi follows, eq. 31)
    INPUTS = controller.interface.CONTROLLER_INPUTS
    INPUT_STARTS = controller.interface.CONTROLLER_INPUT_STARTS
    OUTPUTS = controller.interface.CONTROLLER_OUTPUTS
    INIT_ERRORS = (plant.ParameterError,)

    def _params(self):
        return controller.parameters.controller_params(self.parameter_values())

    def initialise(self):
        self.core = controller.EstimateScaleController(self._params(), t_start=self.t_start)

    def fixed_step(self):
        return self.core.params.h  # the controller samples at its parameter h

    def declared_fixed_step(self):
        return self.PARAMETERS["h"][0]  # FMI 3.0's fixedInternalStepSize: the default of h [s]

    def step_outputs(self, current_time, step_size, q1, q2, dq1, dq2):
        core = self.core
        if self.changed:  # Phi retuned: Psi and the bounds follow
            try:
                core.retune(self._params())
            except plant.ParameterError as exc:
                self.error(f"at t = {current_time!r} s: {exc}", exc.fault)
                return None
            self.changed = False
        try:  # the core's outputs, in CONTROLLER_OUTPUTS' order (the FMU's)
            return core.step(current_time, q1, q2, dq1, dq2)
        except ArithmeticError as exc:  # SingularJacobianError, ControllerFault
            self.error(f"step at t = {current_time!r} s failed: {exc}", support.fault_of_exception(exc))
            return None


# one class object for every instance of this FMU copy (comanip_fmu_support.model_class says why)
ComanipController = support.model_class(ComanipController, globals(), locals())
