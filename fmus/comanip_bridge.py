"""Bridge FMU: the controller FMU's face, with the controller itself on an external target (HIL).

Same inputs and outputs as ComanipController (names, types, units,
causality), so an SSP swaps one for the other by changing the component's
source.  The parameter ``protocol`` selects the wire protocol:

* 1, comanip HIL protocol v1 (hil_link/comanip_v1.py, docs/hil-protocol.md):
  at initialisation it STARTs a session with the target (``host``, ``port``;
  ``mode`` and ``delay_steps`` are sent along, the other controller parameters
  live on the target); each doStep sends the step's inputs and waits for that
  same step's outputs (lockstep), retransmitting a lost request;
* 2, DCP 1.0 (hil_link/comanip_dcp.py over hil_link/dcp, docs/dcp-profile.md):
  the bridge is the DCP master of the slave at ``host``:``port`` described by
  ``dcpx`` (empty: ``comanip target --dcp``'s description); at initialisation
  it registers and configures it (CFG_parameter mode, delay_steps, t_start);
  ``dcp_op_mode`` 2 (NRT): each doStep is one STC_do_step/STC_send_outputs
  lockstep exchange; 1 (SRT): the slave steps on its own clock, each doStep
  sends the inputs and takes its newest outputs, lateness counted.

Every wait is bounded by ``timeout_s``: then the step fails with fmi2Error and
a message naming the target, the step and what was awaited.  Ctrl-C during a
wait ends the call with fmi2Error ("interrupted"), never as a Python exception
inside pythonfmu (which would be a "Fatal py exception").  This FMU carries
``hil_link`` and the controller's interface table (controller/interface.py) in
its resources, and none of the controller's numerical code.
"""

import hashlib
import importlib.util
import json
import os
import sys

from pythonfmu import Fmi2Causality, Fmi2Variability, String
from pythonfmu.enums import Fmi2Status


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
(interface,) = support.load_private(__file__, "controller/interface.py")
hp, cd, dcpx = support.load_private(__file__, "hil_link.comanip_v1", "hil_link.comanip_dcp", "hil_link.dcp.dcpx")

Fmi2Slave = support.ComanipSlave  # pythonfmu finds the model class by "class <Name>(Fmi2Slave):"

PROTOCOLS = {1: "comanip HIL protocol v1", 2: "DCP 1.0"}


class ComanipBridge(Fmi2Slave):
    description = ("Hardware-in-the-loop bridge: the estimate/scale controller's interface, computed by an "
                   "external target over UDP (comanip target: comanip HIL protocol v1 or DCP 1.0, "
                   "docs/hil-protocol.md)")
    PARAMETERS = {
        "protocol": (1, "1", "wire protocol: 1 comanip HIL protocol v1 (docs/hil-protocol.md), 2 DCP 1.0 "
                             "(docs/dcp-profile.md; comanip target --dcp)"),
        "port": (hp.DEFAULT_PORT, "1", "target's UDP port (DCP: the slave's control port)"),
        "timeout_s": (hp.DEFAULT_TIMEOUT_S, "s", "longest wait for the target's reply to one request (DCP: for "
                                                 "one step or one request); then the call fails with fmi2Error"),
        "mode": (1, "1", "0: compensation only (H + LC), 1: estimate/scale (E/S); sent to the target at start"),
        "delay_steps": (1, "1", "the host's extra delay between this output and the plant, in macro steps (as "
                                "ComanipController's delay_steps); sent to the target at start"),
        "dcp_op_mode": (2, "1", "DCP only: 2 non-real time (NRT, lockstep), 1 soft real time (SRT, the slave "
                                "steps on its clock)"),
    }
    RANGES = {"protocol": (1, 2), "port": (1, 65535), "timeout_s": (0.0, hp.MAX_TIMEOUT_S), "mode": (0, 1),
              "delay_steps": (0, 4), "dcp_op_mode": (1, 2)}
    # exactly ComanipController's inputs and outputs (one table; the tests compare the model descriptions)
    INPUTS = interface.CONTROLLER_INPUTS
    INPUT_STARTS = interface.CONTROLLER_INPUT_STARTS
    OUTPUTS = interface.CONTROLLER_OUTPUTS
    INIT_ERRORS = (hp.LinkError,)

    def init_fault(self, exc):
        """A refused parameter, or the target that did not answer (or refused)."""
        return support.faults.FAULT_PARAMETER if exc.parameter else support.faults.FAULT_FAILED

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.host = "127.0.0.1"
        self.dcpx = ""
        self.register_variable(String("host", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                      description="target's host name or IP address (UDP)"))
        self.register_variable(String("dcpx", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                      description="DCP only: the slave description (dcpx file) of the target; "
                                                  "empty: that of comanip target --dcp (h = 1e-4 s)"))
        self.link = None

    def initialise(self):
        self._close()
        if self.protocol == 1:
            link = hp.Link(self.host, self.port, self.timeout_s, self.mode,  # LinkError: a parameter out of range
                           delay_steps=self.delay_steps)
            what = "START"
        elif self.protocol == 2:
            link = self._dcp_link()
            what = "its registration and configuration"
        else:
            raise hp.LinkError(f"parameter protocol = {self.protocol!r} is out of range: allowed 1 (comanip HIL "
                               "protocol v1) or 2 (DCP 1.0)", "protocol")
        try:
            ready = link.start(self.t_start)
        except hp.LinkError:
            link.close()
            raise
        except KeyboardInterrupt:  # Ctrl-C while waiting: an error of this call, not a fatal Python exception
            link.close()
            raise hp.LinkError(f"interrupted (Ctrl-C) while waiting for target {link.target} to answer {what}") \
                from None
        self.link = link
        if self.protocol == 1:
            self.log(f"{self.instance_name}: session 0x{link.session:08x} with target {link.target}: "
                     f"mode {ready['mode']}, p = {ready['p']}, h = {ready['h']!r} s, T = {ready['T']!r} s, "
                     f"T0 = {ready['T0']!r} s, Phi = {ready['Phi']!r}")
        else:
            self.log(f"{self.instance_name}: DCP slave {link.description.name!r} at {link.target} configured: "
                     + ", ".join(f"{k} {v!r}" for k, v in ready.items()))

    def _dcp_link(self):
        if self.dcp_op_mode not in cd.OP_MODES:
            raise hp.LinkError(f"parameter dcp_op_mode = {self.dcp_op_mode!r} is out of range: allowed 2 "
                               "(non-real time) or 1 (soft real time)", "dcp_op_mode")
        if self.dcpx:
            try:
                desc = dcpx.read(self.dcpx)
            except dcpx.DcpxError as exc:
                raise hp.LinkError(f"parameter dcpx = {self.dcpx!r}: {exc}", "dcpx") from None
        else:
            desc = cd.controller_description(interface.CONTROLLER_INPUTS, interface.CONTROLLER_OUTPUTS)
        return cd.DcpLink(self.host, self.port, self.timeout_s, self.mode, self.delay_steps, desc,
                          list(self.INPUTS), list(self.OUTPUTS), op_mode=cd.OP_MODES[self.dcp_op_mode])

    def fixed_step(self):
        return self.link.h  # the target's sampling step (v1: its READY; DCP: the slave's time resolution)

    def step(self, current_time, step_size):
        link = self.link
        h = link.h
        k = int(round((current_time - self.t_start) / h))
        try:
            (self.tau1, self.tau2, self.F_hat_x, self.F_hat_y, self.F_R_x, self.F_R_y,
             self.phase) = link.step(k, current_time, step_size, self.q1, self.q2, self.dq1, self.dq2)
        except hp.LinkError as exc:
            self.error(str(exc), support.faults.FAULT_FAILED)  # names the target, the step (k, t) and the time waited
            return False
        except KeyboardInterrupt:
            link.failed = f"interrupted (Ctrl-C) while waiting for target {link.target}, step k = {k}"
            self.error(link.failed, support.faults.FAULT_FAILED)
            return False
        return True

    def terminate(self):
        """End the session and log the link's counters (a warning if anything was dropped, resent or late)."""
        link = self.link
        if link is None:
            return
        try:
            stopped = link.stop()
        except KeyboardInterrupt:
            stopped = False
        text = f"{self.instance_name}: {link.summary()}"
        if not stopped and link.failed is None:
            text += "; STOP not acknowledged" if self.protocol == 1 else "; the slave did not deregister"
        text += " counters=" + json.dumps(link.counters)
        if self.protocol == 1:
            clean = link.counters["retransmits"] == 0
        else:
            clean = link.counters["late_outputs"] == 0 and link.host_late == 0 and link.skipped == 0
        clean = clean and stopped and link.dropped == 0
        self.log(text, Fmi2Status.ok if clean else Fmi2Status.warning)
        self._close()

    def _close(self):
        if self.link is not None:
            self.link.close()
            self.link = None

    def __del__(self):
        self._close()

    # The external controller's state cannot be saved or restored from here: the build declares
    # canGetAndSetFMUstate="false" for this FMU, and a host that calls them anyway gets an error
    # logged (the shim returns fmi2Error).  They must not raise: pythonfmu turns that into fmi2Fatal.
    def _get_fmu_state(self):
        self.error("fmi2GetFMUstate is not supported: the controller's state lives on the external target")
        return {"comanip_bridge": "no state"}

    def _set_fmu_state(self, state):
        self.error("fmi2SetFMUstate is not supported: the controller's state lives on the external target")


# one class object for every instance of this FMU copy (comanip_fmu_support.model_class says why)
ComanipBridge = support.model_class(ComanipBridge, globals(), locals())
