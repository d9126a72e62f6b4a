"""Bridge FMU: the controller FMU's face, with the controller itself on an external target (HIL).

Same inputs and outputs as ComanipController (names, types, units,
causality), so an SSP swaps one for the other by changing the component's
source.  At initialisation it STARTs a session with the target (``host``,
``port``; ``mode`` is sent along, the other controller parameters live on the
target); each doStep sends the step's inputs and waits for that same step's
outputs (lockstep), retransmitting a lost request, for at most ``timeout_s``:
then the step fails with fmi2Error and a message naming the target, the step
and the time waited.  The wire protocol is controller/hil_protocol.py
(docs/hil-protocol.md), standard library only.
"""

import importlib.util
import json
import os

from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, String
from pythonfmu.enums import Fmi2Status

_HERE = os.path.dirname(os.path.abspath(__file__))


def _load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


support = _load("comanip_fmu_support_bridge", os.path.join(_HERE, "comanip_fmu_support.py"))
_PROTOCOL = os.path.join(_HERE, "comanip_private", "controller", "hil_protocol.py")
if not os.path.exists(_PROTOCOL):  # not bundled (run from the source tree)
    _PROTOCOL = os.path.join(os.path.dirname(_HERE), "controller", "hil_protocol.py")
hp = _load("comanip_hil_protocol_bridge", _PROTOCOL)

# exactly ComanipController's inputs and outputs (tests compare the model descriptions)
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
assert tuple(INPUTS) == hp.INPUT_NAMES and tuple(OUTPUTS) == hp.OUTPUT_NAMES


class ComanipBridge(Fmi2Slave):
    author = "comanip"
    description = ("Hardware-in-the-loop bridge: the estimate/scale controller's interface, computed by an "
                   "external target over UDP (lockstep)")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-4)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        support.forget_module(__name__)
        self.host = "127.0.0.1"
        self.register_variable(String("host", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed,
                                      description="target's host name or IP address (UDP)"))
        self.port = hp.DEFAULT_PORT
        support.declare(self, "port", "parameter", "fixed", "1", "target's UDP port", integer=True)
        self.timeout_s = hp.DEFAULT_TIMEOUT_S
        support.declare(self, "timeout_s", "parameter", "fixed", "s",
                        "longest wait for the target's reply to one request; then the call fails")
        self.mode = 1
        support.declare(self, "mode", "parameter", "fixed", "1",
                        "0: compensation only (H + LC), 1: estimate/scale (E/S); sent to the target at start",
                        integer=True)
        for name, (unit, text) in INPUTS.items():
            setattr(self, name, 0.0)
            support.declare(self, name, "input", "continuous", unit, text)
        for name, (unit, text) in OUTPUTS.items():
            setattr(self, name, 0.0)
            support.declare(self, name, "output", "discrete", unit, text)
        self.t_start = 0.0
        self.link = None
        self.init_error = None

    get_real = support.fast_get_real
    set_real = support.fast_set_real

    def to_xml(self, model_options=None):
        return support.add_unit_definitions(super().to_xml(model_options or {}), self)

    def _error(self, text):
        self.log(f"{self.instance_name}: {text}", Fmi2Status.error)  # comanip's FMI shim returns fmi2Error

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.t_start = start_time

    def exit_initialization_mode(self):
        self._close()
        self.init_error = None
        try:
            self.link = hp.Link(self.host, self.port, self.timeout_s, self.mode)
            ready = self.link.start(self.t_start)
        except hp.LinkError as exc:
            self.init_error = str(exc)
            self._error(self.init_error)
            self._close()
            return
        self.log(f"{self.instance_name}: session 0x{self.link.session:08x} with target {self.link.target}: "
                 f"mode {ready['mode']}, p = {ready['p']}, h = {ready['h']!r} s, T = {ready['T']!r} s, "
                 f"T0 = {ready['T0']!r} s, Phi = {ready['Phi']!r}")

    def do_step(self, current_time, step_size):
        link = self.link
        if link is None:
            self._error(f"not initialised: {self.init_error or 'no session with the target'}")
            return False
        h = link.h
        if abs(step_size - h) > 1e-12 * h:
            self._error(f"communication step {step_size!r} s differs from the controller's sampling step "
                        f"h = {h!r} s (set on the target {link.target})")
            return False
        k = int(round((current_time - self.t_start) / h))
        try:
            (self.tau1, self.tau2, self.F_hat_x, self.F_hat_y, self.F_R_x, self.F_R_y,
             self.phase) = link.step(k, current_time, step_size, self.q1, self.q2, self.dq1, self.dq2)
        except hp.LinkError as exc:
            self._error(str(exc))  # names the target, the step (k, t) and the time waited
            return False
        return True

    def terminate(self):
        link = self.link
        if link is None:
            return
        stopped = link.stop()
        text = f"{self.instance_name}: {link.summary()}"
        if not stopped and link.failed is None:
            text += "; STOP not acknowledged"
        text += " counters=" + json.dumps(link.counters)
        clean = link.dropped == 0 and link.counters["retransmits"] == 0 and stopped
        self.log(text, Fmi2Status.ok if clean else Fmi2Status.warning)
        self._close()

    def _close(self):
        if self.link is not None:
            self.link.close()
            self.link = None

    def __del__(self):
        self._close()

    # The build declares canGetAndSetFMUstate for every comanip FMU, but the
    # external controller's state cannot be saved or restored from here: refuse.
    def _get_fmu_state(self):
        self._error("fmi2GetFMUstate is not supported: the controller's state lives on the external target")
        raise RuntimeError("the HIL bridge cannot save the external controller's state")

    def _set_fmu_state(self, state):
        self._error("fmi2SetFMUstate is not supported: the controller's state lives on the external target")
        raise RuntimeError("the HIL bridge cannot restore the external controller's state")
