"""``comanip target --dcp``: the controller as a DCP 1.0 slave (``docs/dcp-profile.md`` §12).

``ControllerSlave`` puts the controller's numerical core (``controller.EstimateScaleController``, the
parameters of the controller FMU; by default the paper scenario) behind ``hil_link.dcp.Slave`` with
the description ``hil_link.comanip_dcp.controller_description``.  The master sets ``mode``,
``delay_steps`` and ``t_start`` with CFG_parameter; at STC_configure the slave builds a fresh
controller from them (as the v1 target does at START).  Each step computes the controller once:

* NRT (STC_do_step): on the inputs of that step, at the host's time ``t`` (an input), which must be
  t_start + k h for the slave's step count k (else the step fails: the slave goes to ERROR); a
  master that does not configure ``t`` gets t_start + k h.  Outputs bit for bit the controller FMU's.
* SRT: on the slave's clock, at t_start + k h, on the newest inputs; a step whose host time ``t`` has
  not moved since the step before counts as a stale input (the host behind the clock).

``run_dcp_target`` is the command's serving loop: it prints what it serves, each session's events and,
at SIGINT/SIGTERM, the slave's counters.
"""

import json
import signal
import sys

from comanip.controller import EstimateScaleController
from comanip.controller.interface import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
from comanip.controller.parameters import controller_params
from comanip.hil_link import comanip_dcp as cd
from comanip.hil_link.comanip_v1 import start_time_problem
from comanip.hil_link.dcp import dcpx
from comanip.hil_link.dcp.constants import OpMode, State
from comanip.hil_link.dcp.slave import Slave
from comanip.plant.errors import Error

from ..files import write_atomic
from .target import _peer_text, _raise_stop, _Stop, parameter_summary

__all__ = ["ControllerSlave", "run_dcp_target", "DcpxWriteError", "DEFAULT_MASTER_TIMEOUT_S", "MAX_MASTER_TIMEOUT_S"]


class DcpxWriteError(Error, OSError):
    """The dcpx file could not be written (``--write-dcpx``)."""

_OUTPUTS = tuple(CONTROLLER_OUTPUTS)


class _Session:
    __slots__ = ("master", "op_mode", "core", "params", "t_start", "h", "has_t", "last_t", "stale_inputs",
                 "counters0")

    def __init__(self, master, counters):
        self.master = master
        self.op_mode = None
        self.core = self.params = None
        self.t_start = 0.0
        self.h = None
        self.has_t = False  # the master configured the input t
        self.last_t = None
        self.stale_inputs = 0
        self.counters0 = dict(counters)


DEFAULT_MASTER_TIMEOUT_S = 10.0  # a master that sends nothing for this long is gone (docs/dcp-profile.md, §5)
MAX_MASTER_TIMEOUT_S = 86400.0


class ControllerSlave:
    """The controller's core as a DCP slave on ``host``:``port`` (0: a free port, then in ``description``).

    ``values``: Controller parameter values over the defaults (as ``comanip target --ssv``);
    ``log(text)``: where session events go.  During a session only the master is listened to: every PDU
    from another address or port is dropped unanswered and counted (``foreign_source``; ``SlaveCore``
    ``master_only``).  A master that itself sends nothing for ``master_timeout_s`` [s] is taken as gone:
    its session ends and any master may register, from any port; a STC_register from the master's own
    address starts a new session at once (a master started again on its fixed port); one from another
    address is refused while the master is heard from (``SlaveCore`` ``takeover``).
    """

    def __init__(self, values=None, host="127.0.0.1", port=cd.DEFAULT_PORT, log=None, spin_s=0.0005,
                 master_timeout_s=DEFAULT_MASTER_TIMEOUT_S):
        self.values = dict(values or {})
        self.params = controller_params(self.values)  # ParameterError now rather than at the first session
        self.log = log or (lambda text: None)
        desc = cd.controller_description(CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, self.params.h, host, port,
                                         mode=self.params.mode, delay_steps=self.params.delay_steps)
        self._time_vr = desc.variable(cd.TIME_INPUT).value_reference
        self.slave = Slave(desc, self._step, configure=self._configure, spin_s=spin_s, takeover=True,
                           master_timeout_s=master_timeout_s, master_only=True)
        self.master_timeout_s = master_timeout_s
        self.description = desc
        self.session = None
        self.sessions = 0

    # ------------------------------------------------------------------ the slave's callbacks
    def _configure(self, parameters):
        core = self.slave.core
        s = self._current(core)
        try:
            params = controller_params(dict(self.values, mode=parameters["mode"],
                                            delay_steps=parameters["delay_steps"]))
        except Exception as exc:
            self.log(f"session from {_peer_text(s.master)}: configuration refused: {exc}")
            raise
        t_start = float(parameters["t_start"])
        problem = start_time_problem(t_start, params.h)
        if problem:
            self.log(f"session from {_peer_text(s.master)}: configuration refused: {problem}")
            raise ValueError(problem)
        s.params, s.t_start, s.h = params, t_start, params.h
        s.core = EstimateScaleController(params, t_start=s.t_start)
        s.has_t = any(vr == self._time_vr for table in core.inputs.values() for vr, _ in table.values())
        self.log(f"session from {_peer_text(s.master)}: {core.op_mode.name}, mode {params.mode}, delay_steps "
                 f"{params.delay_steps}, t_start {s.t_start!r} s" + ("" if s.has_t else "; no input t"))

    def _step(self, k, t, dt, inputs):
        s = self.session
        nrt = self.slave.core.op_mode is OpMode.NRT
        if nrt and s.has_t:  # the host's t_k, bit for bit as the controller FMU gets it
            t = inputs[cd.TIME_INPUT]
            if int(round((t - s.t_start) / s.h)) != k:
                text = f"host time t = {t!r} s is not t_start + k h = {s.t_start + k * s.h!r} s (k = {k})"
                self.log(f"session from {_peer_text(s.master)}: step k = {k} refused: {text}")
                raise ValueError(text)
        else:
            t = s.t_start + k * s.h
            if not nrt and s.has_t:
                th = inputs[cd.TIME_INPUT]
                if th == s.last_t:
                    s.stale_inputs += 1
                s.last_t = th
        if k == 0:
            self.log(f"session from {_peer_text(s.master)}: first step at t = {t!r} s")
        try:
            out = s.core.step(t, inputs["q1"], inputs["q2"], inputs["dq1"], inputs["dq2"])
        except ArithmeticError as exc:  # SingularJacobianError, ControllerFault, ZeroDivisionError
            self.log(f"session from {_peer_text(s.master)}: step k = {k} at t = {t!r} s failed: {exc} "
                     "(the slave goes to ERROR)")
            raise
        return dict(zip(_OUTPUTS, out))

    # ------------------------------------------------------------------ session events
    def _current(self, core):
        """The session of the master the slave serves now (ending one that is over or taken over)."""
        s = self.session
        if s is not None and (core.state is State.ALIVE or core.master != s.master):
            self._end(core)
            s = None
        if s is None and core.state is not State.ALIVE:
            self.sessions += 1
            s = self.session = _Session(core.master, core.counters)
            s.op_mode = core.op_mode
        return s

    def watch(self, core):
        """Called by the serving loop after every batch of datagrams: logs sessions ending."""
        self._current(core)
        return False

    def _end(self, core):
        s = self.session
        self.session = None
        c, c0 = core.counters, s.counters0
        how = "ended"
        if c["masters_vanished"] > c0["masters_vanished"]:
            how = f"ended: master vanished ({core.abandoned}); back to ALIVE"
        elif c["takeovers"] > c0["takeovers"]:
            how = f"taken over by another master ({core.abandoned})"
        elif c["reregisters"] > c0["reregisters"]:
            how = "ended: its master registered again (started again on the same port)"
        text = f"session from {_peer_text(s.master)} {how} after {c['steps'] - c0['steps']} steps"
        if s.op_mode is OpMode.SRT:
            text += (f" (soft real time: {c['late_steps'] - c0['late_steps']} steps late by more than h/2, max "
                     f"{core.max_late_s * 1e3:.2f} ms; {s.stale_inputs} stale inputs)")
        self.log(text)

    def serve(self, duration_s=None):
        return self.slave.serve(duration_s=duration_s, until=self.watch)

    def close(self):
        self.slave.close()


def run_dcp_target(host, port, values, source_note, write_dcpx=None, spin_s=0.0005, out=sys.stdout,
                   master_timeout_s=DEFAULT_MASTER_TIMEOUT_S):
    """``comanip target --dcp``: bind, write the dcpx if asked, serve until SIGINT/SIGTERM, print the counters; 0.

    OSError if the port cannot be bound or the dcpx cannot be written.
    """

    def say(text):
        out.write(text + "\n")
        out.flush()

    if write_dcpx is not None:
        check_dcpx_target(write_dcpx)  # before anything is bound or said: a device, FIFO, link, file of the user's
    target = ControllerSlave(values, host, port, log=say, spin_s=spin_s, master_timeout_s=master_timeout_s)
    previous = {sig: signal.signal(sig, _raise_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    reason = None
    try:
        try:
            bound = (target.slave.host, target.slave.port)
            d = target.description
            say(f"comanip target: controller on udp {_peer_text(bound)} (DCP 1.0 slave {d.name!r}, uuid {d.uuid}, "
                f"NRT and SRT, docs/dcp-profile.md section 12)")
            say(f"parameters: {source_note}: {parameter_summary(target.params)}")
            say("mode, delay_steps, t_start: set by each master (CFG_parameter)")
            say(f"a master that sends nothing for {master_timeout_s:g} s is gone: its session ends (--master-timeout)")
            say("during a session only its master's address and port are listened to: other PDUs are dropped")
            if write_dcpx is not None:
                _write(write_dcpx, d)
                say(f"dcpx: {write_dcpx}")
            if not (bound[0].startswith("127.") or bound[0] == "::1"):
                say("warning: not a loopback address; DCP has no authentication")
            say("ready")
            target.serve()
        except _Stop as stop:
            reason = str(stop)
        if target.session is not None:
            target._end(target.slave.core)
        target.close()
        say("counters: " + json.dumps(target.slave.counters))
        say(target.slave.summary())
        say(f"stopped ({reason})")
    finally:
        target.close()
        if reason is None:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return 0


DCPX_MARK = b'generationTool="comanip"'  # what every dcpx file comanip writes says in its root element


def is_comanip_dcpx(path):
    """True if ``path`` is a regular file holding a DCP slave description comanip wrote."""
    from ..files import has_marker

    return has_marker(path, DCPX_MARK, where="head", size=4096)


def check_dcpx_target(path):
    """Refuse (files.WriteRefused, exit 2) a --write-dcpx path comanip would not replace, before the target starts."""
    from ..files import check_target

    check_target(path, provable=is_comanip_dcpx, why="a dcpx file comanip wrote")


def _write(path, description):
    text = dcpx.to_xml(description).decode("utf-8")
    try:  # never over a device, FIFO, link or a file of the user's: only over a dcpx file comanip wrote
        write_atomic(path, text, replace=False, provable=is_comanip_dcpx, why="a dcpx file comanip wrote")
    except OSError as exc:
        raise DcpxWriteError(exc.errno, exc.strerror) from None
