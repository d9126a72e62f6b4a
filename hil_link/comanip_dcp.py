"""comanip's controller as a DCP 1.0 slave: its slave description and the bridge's end of the link.

The DCP profile is ``docs/dcp-profile.md``; section 12 there describes this slave.

* ``controller_description(inputs, outputs, h, host, port)``: the dcpx of ``comanip target --dcp``
  as a ``dcp.SlaveDescription``, built from the Controller's interface table
  (``controller/interface.py``, passed in: this package imports nothing outside itself).  Inputs
  q1, q2, dq1, dq2 and the host's time ``t``; outputs tau1 ... phase (all Float64, with units);
  parameters ``mode``, ``delay_steps`` and ``t_start`` (set by CFG_parameter); NonRealTime (one
  fixed step per STC_do_step) and SoftRealTime; one fixed time resolution = the controller's
  sampling step h.
* ``DcpLink``: the bridge's side, the face of ``comanip_v1.Link`` (``start``, ``step``, ``stop``,
  ``close``, ``summary``, ``counters``, ``failed``) over ``dcp.Master``: NRT lockstep (one
  STC_do_step and STC_send_outputs per step) or SRT (the slave steps on its own clock; each step
  sends the inputs and takes the newest outputs, waiting for the next when none is new).

Standard library only; imported by the bridge FMU from its private copy of ``hil_link``.
"""

import math
import time
import xml.etree.ElementTree as ET
from fractions import Fraction

from ..plant.time_grid import MACRO_STEP
from .comanip_v1 import DEFAULT_PORT, LinkError, check_link_parameters
from .dcp import dcpx
from .dcp.constants import DataType, OpMode
from .dcp.master import MASTER_DROP_REASONS, DcpError, DcpTimeout, Master

__all__ = ["SLAVE_NAME", "SLAVE_UUID", "TIME_INPUT", "PARAMETERS", "BASE_UNITS", "OP_MODES", "DEFAULT_PORT",
           "resolution_of", "controller_description", "DcpLink"]

SLAVE_NAME = "comanip_controller"
SLAVE_UUID = "b2a9e850-73aa-43ab-baa4-15723b68d0ea"  # fixed: STC_register must name it
TIME_INPUT = "t"  # the host's communication point t_k, sent beside q and dq (NRT: checked and used by the slave)

# Parameters the master sets with CFG_parameter before STC_prepare: name -> (vr, type, start, (min, max), unit, text)
PARAMETERS = {
    "mode": (20, DataType.int32, 1, (0, 1), None, "0: compensation only (H + LC), 1: estimate/scale (E/S)"),
    "delay_steps": (21, DataType.int32, 1, (0, 4), None,
                    "the host's extra delay between the controller's output and the plant, in steps "
                    "(the controller's delay_steps, docs/design.md 'Host delay')"),
    "t_start": (22, DataType.float64, 0.0, None, "s", "the host's start time: step k is at t_start + k h"),
}
_INPUT_VR0 = 1  # q1, q2, dq1, dq2, t: 1 ... 5
_OUTPUT_VR0 = 10  # tau1 ... phase: 10 ... 16

# SI base-unit exponents of the units in the dcpx (UnitDefinitions); the FMUs use the same (a test compares)
BASE_UNITS = {"1": {}, "s": {"s": 1}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "N": {"kg": 1, "m": 1, "s": -2},
              "N.m": {"kg": 1, "m": 2, "s": -2}}

OP_MODES = {1: OpMode.SRT, 2: OpMode.NRT}  # the bridge's dcp_op_mode parameter: DCP's own op-mode ids


def resolution_of(h):
    """(numerator, denominator) u32 of the time resolution that is the step h [s]; ValueError if none is h exactly."""
    if not (isinstance(h, float) and math.isfinite(h) and h > 0.0):
        raise ValueError(f"step h = {h!r} s is not a finite number > 0")
    f = Fraction(repr(h)).limit_denominator(0xFFFFFFFF)
    if f.numerator > 0xFFFFFFFF or f.numerator < 1 or f.numerator / f.denominator != h:
        raise ValueError(f"step h = {h!r} s is no fraction n/d of 32-bit integers (a DCP time resolution)")
    return f.numerator, f.denominator


def _units_element(units):
    root = ET.Element("UnitDefinitions")
    for name in sorted(units):
        u = ET.SubElement(root, "Unit", {"name": name})
        if BASE_UNITS[name]:
            ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[name].items()})
    return root


def controller_description(inputs, outputs, h=MACRO_STEP, host="127.0.0.1", port=DEFAULT_PORT, mode=1, delay_steps=1):
    """The SlaveDescription of ``comanip target --dcp`` (``docs/dcp-profile.md`` §12).

    Parameters
    ----------
    inputs, outputs : dict
        The Controller's interface tables, name -> (unit, description), in order
        (``controller.interface.CONTROLLER_INPUTS`` / ``CONTROLLER_OUTPUTS``).
    h : float
        The controller's sampling step [s]: the one time resolution (fixed).
    host, port : str, int
        The UDP_IPv4 Control address (port 0: the slave binds a free one and writes it back).
    mode, delay_steps : int
        The start values of those parameters (what a master that does not set them gets).
    """
    num, den = resolution_of(h)
    V = dcpx.Variable
    variables, units = [], set()
    table = [*((n, u, t) for n, (u, t) in inputs.items()),
             (TIME_INPUT, "s", "the host's communication point t_k at which q and dq were sampled")]
    for i, (name, unit, text) in enumerate(table):
        units.add(unit)
        variables.append(V(name, _INPUT_VR0 + i, "Input", DataType.float64, (0.0,), description=text,
                           type_attributes={"unit": unit}))
    for i, (name, (unit, text)) in enumerate(outputs.items()):
        units.add(unit)
        variables.append(V(name, _OUTPUT_VR0 + i, "Output", DataType.float64, description=text,
                           type_attributes={"unit": unit}, attributes={"variability": "discrete"}))
    starts = {"mode": mode, "delay_steps": delay_steps}
    for name, (vr, dtype, start, bounds, unit, text) in PARAMETERS.items():
        start = starts.get(name, start)
        attrs = {}
        if bounds is not None:
            attrs = {"min": str(bounds[0]), "max": str(bounds[1])}
        if unit is not None:
            attrs["unit"] = unit
            units.add(unit)
        variables.append(V(name, vr, "Parameter", dtype, (start,), description=text, type_attributes=attrs,
                           attributes={"variability": "fixed"}))
    return dcpx.SlaveDescription(
        name=SLAVE_NAME, uuid=SLAVE_UUID,
        attributes={"description": "comanip's estimate/scale co-manipulation controller (comanip target --dcp)",
                    "generationTool": "comanip"},
        soft_real_time=True, non_real_time=dcpx.NonRealTime(1, True),
        resolutions=[dcpx.Resolution(num, den, fixed=True)],
        control_host=host, control_port=port, io_ports=dcpx.PortSet(ranges=[(1, 65535)]),
        capabilities={"canAcceptConfigPdus": True, "canHandleReset": True, "canHandleVariableSteps": False},
        variables=variables, other_elements={"UnitDefinitions": _units_element(units)})


class DcpLink:
    """The bridge's end of a DCP link to one controller slave: ``start``, ``step`` per macro step, ``stop``.

    Parameters
    ----------
    host, port, timeout_s, mode, delay_steps :
        As the bridge's parameters (``timeout_s`` in (0, MAX_TIMEOUT_S] bounds every wait [s]).
    description : dcp.SlaveDescription
        The slave's description (``controller_description`` or a dcpx read from a file).  It must
        have the Inputs q1, q2, dq1, dq2 and the Outputs named by ``outputs``; the input ``t`` and the
        parameters mode, delay_steps, t_start are sent only if it declares them.
    inputs, outputs : sequence of str
        The bridge's input and output names (the Controller's interface), in order.
    op_mode : OpMode
        NRT (lockstep) or SRT.
    local_port : int
        The master's own UDP port (0: a free one; DCPLib's example master uses a fixed one).
    """

    def __init__(self, host, port, timeout_s, mode, delay_steps, description, inputs, outputs, op_mode=OpMode.NRT,
                 spin_s=None, local_port=0):
        check_link_parameters(host, port, timeout_s, mode)
        self.target = f"{host}:{port}"
        self.timeout_s = float(timeout_s)
        self.op_mode = OpMode(op_mode)
        if self.op_mode not in (OpMode.NRT, OpMode.SRT):
            raise LinkError(f"DCP op mode {self.op_mode.name} is not supported (NRT or SRT)")
        d = self.description = description
        names = {v.name: v for v in d.variables}
        missing = [n for n in (*inputs, *outputs) if n not in names]
        if missing:
            raise LinkError(f"slave description {d.name!r} has no variable {missing[0]!r} (it needs the Inputs "
                            f"{', '.join(inputs)} and the Outputs {', '.join(outputs)})")
        wrong = [n for n in (*inputs, *outputs) if names[n].data_type is not DataType.float64
                 or names[n].dimensions or names[n].causality != ("Input" if n in inputs else "Output")]
        if wrong:
            raise LinkError(f"slave description {d.name!r}: variable {wrong[0]!r} is not a scalar Float64 "
                            f"{'Input' if wrong[0] in inputs else 'Output'}")
        if self.op_mode is OpMode.NRT and d.non_real_time is None:
            raise LinkError(f"slave description {d.name!r} offers no NonRealTime op mode")
        if self.op_mode is OpMode.SRT and not d.soft_real_time:
            raise LinkError(f"slave description {d.name!r} offers no SoftRealTime op mode")
        self.input_names = list(inputs)
        if TIME_INPUT in names and names[TIME_INPUT].causality == "Input":
            self.input_names.append(TIME_INPUT)
        self.output_names = list(outputs)
        self.parameters = {}
        for name, value in (("mode", mode), ("delay_steps", delay_steps), ("t_start", None)):
            v = names.get(name)
            if v is None or v.causality != "Parameter":
                continue
            lo, hi = v.type_attributes.get("min"), v.type_attributes.get("max")
            if value is not None and ((lo is not None and value < float(lo)) or (hi is not None and value > float(hi))):
                raise LinkError(f"parameter {name} = {value!r} is out of range: allowed [{lo}, {hi}] "
                                f"(slave description {d.name!r})", name)
            self.parameters[name] = value
        num, den = d.default_resolution()
        self.h = num / den  # the slave's step: the host must use it
        kwargs = {} if spin_s is None else {"spin_s": spin_s}
        try:
            self.master = Master(d, slave=(host, port), timeout_s=self.timeout_s, port=local_port, **kwargs)
        except DcpError as exc:
            raise LinkError(str(exc)) from None
        self.counters = self.master.counters
        self.steps = 0
        self.failed = None
        self.running = False
        self.rtt_sum = 0.0
        self.rtt_max = 0.0
        self.host_late = 0  # SRT: steps at which a newer output was already waiting (the host behind the clock)
        self.skipped = 0  # SRT: outputs superseded before a step took them
        self._taken_seq = None
        self._taken = 0
        self._clock = time.perf_counter

    # ------------------------------------------------------------------ life cycle
    def start(self, t_start):
        """Register, configure (mode, delay_steps, t_start), prepare, configure; NRT: run.  Returns a summary dict.

        A Ctrl-C may end it anywhere (KeyboardInterrupt; the bridge closes the link): every moment of it is a
        wait for the slave or on the way to one (orchestrator/session/stops.py, the mark below).
        """
        _comanip_interruptible_wait = True  # noqa: F841
        m = self.master
        if "t_start" in self.parameters:
            self.parameters["t_start"] = float(t_start)
        try:
            m.register(self.op_mode)
            m.configure_data(inputs=self.input_names, outputs=self.output_names, parameters=self.parameters)
            m.prepare()
            m.configure()
            if self.op_mode is OpMode.NRT:
                m.run(0)
                self.running = True
        except DcpError as exc:
            self.failed = f"DCP {self.op_mode.name} start{self._timeout_note(exc)}: {exc}"
            raise LinkError(self.failed) from None
        return {"op_mode": self.op_mode.name, "h": self.h, **self.parameters}

    def step(self, k, t, h, q1, q2, dq1, dq2):
        """The slave's outputs (in ``outputs`` order) for the inputs sampled at step k, time t [s]."""
        _comanip_interruptible_wait = True  # noqa: F841 - a Ctrl-C may end it anywhere (see start)
        m = self.master
        values = m.inputs
        values["q1"], values["q2"], values["dq1"], values["dq2"] = q1, q2, dq1, dq2
        if len(self.input_names) > 4:
            values[TIME_INPUT] = t
        t0 = self._clock()
        try:
            if self.op_mode is OpMode.NRT:
                out = m.step(None, timeout_s=self.timeout_s)
            else:
                out = self._srt_step()
        except DcpError as exc:
            self.failed = f"DCP step k = {k} (t = {t:.9g} s){self._timeout_note(exc)}: {exc}"
            raise LinkError(self.failed) from None
        rtt = self._clock() - t0
        self.steps += 1
        self.rtt_sum += rtt
        if rtt > self.rtt_max:
            self.rtt_max = rtt
        return tuple(out[n] for n in self.output_names)

    def _timeout_note(self, exc):
        return f", timeout_s = {self.timeout_s:g} s" if isinstance(exc, DcpTimeout) else ""

    def _srt_step(self):
        m = self.master
        m.send_inputs()
        if not self.running:  # the slave's clock starts with the first step's inputs in place
            m.run(0)
            self.running = True
        m.receive(0.0)  # take what has arrived, without waiting
        m.check_running()
        if m.outputs_received > self._taken:
            if self._taken:
                self.host_late += 1
        else:
            m.next_outputs(self.timeout_s)
        if self._taken_seq is not None:
            self.skipped += ((m.output_seq - self._taken_seq) & 0xFFFF) - 1
        self._taken_seq = m.output_seq
        self._taken = m.outputs_received
        return m.outputs

    def stop(self, wait_s=0.2):
        """Stop and deregister the slave; True if it is back in ALIVE.  Never raises.

        After a failure each request waits at most ``wait_s`` (the slave may be gone).
        """
        return self.master.close(wait_s=min(wait_s, self.timeout_s) if self.failed is not None else None)

    def close(self):
        try:
            self.master.sock.close()
        except OSError:
            pass

    @property
    def dropped(self):
        return sum(self.counters[r] for r in MASTER_DROP_REASONS)

    def summary(self):
        """One line: protocol, steps, round trips; in SRT the lateness; the master's counters."""
        mean = self.rtt_sum / self.steps if self.steps else 0.0
        text = (f"DCP {self.op_mode.name} link to {self.description.name!r} at {self.target}: {self.steps} steps, "
                f"step mean {mean * 1e6:.0f} us, max {self.rtt_max * 1e6:.0f} us")
        if self.op_mode is OpMode.SRT:
            c = self.counters
            text += (f"; soft real time: {c['late_outputs']} outputs late (max {self.master.max_late_s * 1e3:.2f} ms),"
                     f" {self.host_late} steps behind the slave's clock, {self.skipped} outputs skipped")
        return text + "; " + self.master.summary()

