"""A DCP master for one slave on UDP_IPv4, generic over the slave's dcpx (``docs/dcp-profile.md`` §7).

``Master(description)`` opens one UDP socket (control and data: the slave's responses, notifications
and outputs all come to it) and drives the slave through its life cycle:

    m = Master(dcpx.read("slave.dcpx"), timeout_s=1.0)
    m.open(OpMode.NRT)              # STC_register, CFG_*, STC_prepare, STC_configure, STC_run x 2
    y = m.step({"u": 1.0})          # DAT inputs, STC_do_step, STC_send_outputs -> outputs by name
    m.close()                       # STC_stop, STC_deregister (never raises), socket closed

Every request waits for its response and for the state change it causes (the next request carries
the state the slave notified, as DCP requires), each wait bounded by ``timeout_s``: nothing here can
hang.  A refusal raises ``DcpError`` naming the PDU, its sequence id, the state it was sent in and the
slave's error code; silence raises ``DcpTimeout`` naming what was awaited and the last state seen.
Requests are never retransmitted: a DCP slave refuses a repeated sequence id.

In soft real time (``open(OpMode.SRT)``) the slave steps on its own clock: ``send_inputs`` sends
values whenever they change, ``receive(seconds)`` collects outputs; ``outputs`` holds the latest
values, ``next_outputs(timeout)`` waits for the next ones, and ``counters["late_outputs"]`` counts the
outputs that arrived more than half a period after their slot (slots anchored at the first output).
Hard real time (HRT) is not supported: ``register(OpMode.HRT)`` raises DcpError.

Standard library only.
"""

import math
import os
import select
import socket
import time

from ...plant.errors import Error as ComanipError
from . import pdu as P
from .constants import MAX_PDU, Error, OpMode, PduType, Scope, State, TransportProtocol
from .values import PayloadCodec, check_value, count_of

__all__ = ["Master", "DcpError", "DcpTimeout", "IN_DATA_ID", "OUT_DATA_ID", "MASTER_DROP_REASONS"]

IN_DATA_ID = 1  # data id of the master -> slave inputs
OUT_DATA_ID = 2  # data id of the slave -> master outputs
RECV_BUFFER = 2048
_U16 = 0xFFFF

MASTER_DROP_REASONS = P.DROP_REASONS + (
    "wrong_peer",  # a datagram from an address other than the slave's control address
    "wrong_sender",  # a response or notification naming another slave id
    "stale_response",  # a response to an earlier request (or to none)
    "unknown_data_id",  # DAT for a data id the slave was not configured to send
    "data_bad_length",  # DAT whose payload does not match the configured outputs
    "stale_data",  # DAT not newer than the last one taken
)


class DcpError(ComanipError, RuntimeError):
    """The slave refused a request, failed, or the master was used out of order."""


class DcpTimeout(DcpError):
    """The slave did not answer or reach a state within the timeout."""


class Master:
    """The master side of one DCP slave.

    Parameters
    ----------
    description : dcpx.SlaveDescription
        The slave's description: UUID, version, op modes, resolutions, ports and variables.
    slave : (str, int), optional
        The slave's control address; default the description's Control host and port.
    host, port : str, int
        The master's own address (port 0: a free one).  The slave sends its outputs there.
    dcp_id : int
        The id the slave is registered as (STC_register's receiver), 1..255.
    timeout_s : float
        Default bound of every wait [s].
    spin_s : float
        How long a wait polls without sleeping before it sleeps in poll(2) [s].
    """

    def __init__(self, description, *, slave=None, host="127.0.0.1", port=0, dcp_id=1, timeout_s=2.0,
                 spin_s=0.0002):
        if slave is None:
            if description.control_port is None:
                raise DcpError(f"slave description {description.name!r} has no Control port; give slave=(host, port)")
            slave = (description.control_host or "127.0.0.1", description.control_port)
        if not 1 <= dcp_id <= 255:
            raise DcpError(f"dcp_id {dcp_id} is not in [1, 255]")
        if not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s) and timeout_s > 0):
            raise DcpError(f"timeout_s = {timeout_s!r} must be > 0 (seconds)")
        self.description = description
        try:
            self.slave = (socket.gethostbyname(slave[0]), int(slave[1]))
        except OSError as exc:
            raise DcpError(f"cannot resolve the slave's host {slave[0]!r}: {exc}") from None
        self.dcp_id = dcp_id
        self.timeout_s = float(timeout_s)
        self.spin_s = float(spin_s)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise DcpError(f"cannot bind the DCP master's socket to {host}:{port}: {exc.strerror}") from None
        self.sock.setblocking(False)
        self.host, self.port = self.sock.getsockname()[:2]
        self._poll = select.poll()
        self._poll.register(self.sock, select.POLLIN)
        self._rx = bytearray(RECV_BUFFER)
        self._clock = time.monotonic
        self.counters = dict.fromkeys(("sent", "received", "acks", "nacks", "notifications", "data_in", "data_out",
                                       "data_gaps", "steps", "late_outputs"), 0)
        self.counters.update(dict.fromkeys(MASTER_DROP_REASONS, 0))
        self.state = State.ALIVE  # the slave's state as last notified
        self.states = []  # the states notified, in order (the last few thousand)
        self.op_mode = None
        self.seq = 0  # the next request's pdu_seq_id (DCPLib's master starts at 0 too)
        self._register_seq = None
        self._responses = {}  # resp_seq_id -> response PDU
        self._awaited = None
        self.params = {}  # vr -> value of the parameters configured
        self.input_names = []
        self.output_names = []
        self.inputs = {}  # name -> value last sent
        self.outputs = {}  # name -> value last received
        self.output_seq = None  # pdu_seq_id of the last output DAT taken
        self.outputs_received = 0
        self.max_late_s = 0.0
        self._in_codec = None
        self._out_codec = None
        self._data_seq_out = 0
        self._srt_anchor = None
        self._out_slot = 0  # output PDUs the slave has sent so far, by their sequence ids
        self.period_s = None

    # ------------------------------------------------------------------ life cycle, high level
    def open(self, op_mode=OpMode.NRT, *, inputs=None, outputs=None, steps=1, time_res=None, parameters=None,
             start_time=0, timeout_s=None):
        """Register, configure every input and output, prepare, configure and run: the slave is RUNNING.

        See ``configure_data`` for ``inputs``, ``outputs``, ``steps``, ``time_res``, ``parameters``;
        ``start_time``: Unix time [s] at which a real-time slave starts (0: now).
        """
        self.register(op_mode, timeout_s=timeout_s)
        self.configure_data(inputs=inputs, outputs=outputs, steps=steps, time_res=time_res, parameters=parameters,
                            timeout_s=timeout_s)
        self.prepare(timeout_s=timeout_s)
        self.configure(timeout_s=timeout_s)
        self.run(start_time, timeout_s=timeout_s)
        return self

    def close(self, wait_s=None):
        """Stop and deregister the slave if it is registered, then close the socket.  Never raises.

        Returns True if the slave ended in ALIVE (or never left it).
        """
        ok = True
        try:
            if self.state not in (State.ALIVE, State.STOPPED, State.ERROR_HANDLING, State.ERROR_RESOLVED,
                                  State.CONFIGURATION):
                self.stop(timeout_s=wait_s)
            if self.state in (State.STOPPED, State.ERROR_RESOLVED, State.CONFIGURATION):
                self.deregister(timeout_s=wait_s)
        except (DcpError, OSError):
            ok = False
        try:
            self.sock.close()
        except OSError:
            pass
        return ok and self.state is State.ALIVE

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ state commands
    def register(self, op_mode=OpMode.NRT, timeout_s=None):
        """STC_register in ``op_mode``; waits for CONFIGURATION."""
        d = self.description
        op_mode = OpMode(op_mode)
        if op_mode is OpMode.HRT:
            raise DcpError("hard real time (HRT) is not supported by this master: use SRT or NRT")
        seq = self.seq
        self._register_seq = seq
        self._command(P.STC_register(seq, self.dcp_id, State.ALIVE, P.uuid_bytes(d.uuid), op_mode, d.major, d.minor),
                      State.CONFIGURATION, timeout_s)
        self.op_mode = op_mode

    def prepare(self, timeout_s=None):
        self._command(P.STC_prepare(self.seq, self.dcp_id, self.state), State.PREPARED, timeout_s)

    def configure(self, timeout_s=None):
        self._command(P.STC_configure(self.seq, self.dcp_id, self.state), State.CONFIGURED, timeout_s)

    def initialize(self, timeout_s=None):
        """STC_initialize then STC_send_outputs: the slave's initialization outputs; back in CONFIGURED."""
        self._command(P.STC_initialize(self.seq, self.dcp_id, self.state), State.INITIALIZED, timeout_s)
        self._command(P.STC_send_outputs(self.seq, self.dcp_id, self.state), State.CONFIGURED, timeout_s)
        return dict(self.outputs)

    def run(self, start_time=0, timeout_s=None):
        """STC_run from CONFIGURED (-> SYNCHRONIZED) and again (-> RUNNING).

        A real-time slave starts at ``start_time`` (Unix time [s], 0 = now); the wait for SYNCHRONIZED
        covers the delay until then.
        """
        timeout = self.timeout_s if timeout_s is None else timeout_s
        delay = max(0.0, start_time - time.time()) if start_time else 0.0
        self._command(P.STC_run(self.seq, self.dcp_id, self.state, start_time), State.SYNCHRONIZED, timeout + delay)
        self._command(P.STC_run(self.seq, self.dcp_id, self.state, 0), State.RUNNING, timeout)

    def stop(self, timeout_s=None):
        self._command(P.STC_stop(self.seq, self.dcp_id, self.state), State.STOPPED, timeout_s)

    def deregister(self, timeout_s=None):
        self._command(P.STC_deregister(self.seq, self.dcp_id, self.state), State.ALIVE, timeout_s)
        self.op_mode = None

    def reset(self, timeout_s=None):
        """STC_reset (from STOPPED or ERROR_RESOLVED) -> CONFIGURATION, configuration cleared.

        Afterwards the slave expects the sequence id after STC_register's again (DCPLib does so;
        DCPLib's own master does not follow it), and so does this master.
        """
        self._command(P.STC_reset(self.seq, self.dcp_id, self.state), State.CONFIGURATION, timeout_s)
        self.seq = (self._register_seq + 1) & _U16

    def clear(self, timeout_s=None):
        """CFG_clear (in CONFIGURATION): the slave forgets its configuration; sequence ids restart as after reset."""
        self._cfg(P.CFG_clear(self.seq, self.dcp_id), timeout_s)
        self.seq = (self._register_seq + 1) & _U16

    def query_state(self, timeout_s=None):
        """INF_state: the state the slave reports (RSP_state_ack)."""
        return State(self._request(P.INF_state(self.seq, self.dcp_id), timeout_s).state_id)

    def query_error(self, timeout_s=None):
        """INF_error: the slave's error code (RSP_error_ack)."""
        return Error(self._request(P.INF_error(self.seq, self.dcp_id), timeout_s).error_code)

    # ------------------------------------------------------------------ configuration
    def configure_data(self, *, inputs=None, outputs=None, steps=1, time_res=None, parameters=None, timeout_s=None):
        """Send the CFG_* PDUs for one input data id and one output data id (CONFIGURATION state).

        Parameters
        ----------
        inputs, outputs : sequence of str, optional
            Variable names, in payload order; default every Input / every Output of the description.
            Inputs go in data id IN_DATA_ID, outputs in OUT_DATA_ID.
        steps : int
            CFG_steps of the outputs: one output PDU per ``steps`` base steps (soft real time).
        time_res : (int, int), optional
            CFG_time_res numerator, denominator [s]; default the description's fixed/recommended/first.
        parameters : dict, optional
            Values by name for Parameter / StructuralParameter variables; every structural parameter
            is sent (its start value unless given), other parameters only if given.
        """
        d = self.description
        self.output_seq = None  # a slave configured afresh numbers its data from 0 again
        self._srt_anchor = None
        self._data_seq_out = 0
        self.input_names = [v.name for v in d.of("Input")] if inputs is None else list(inputs)
        self.output_names = [v.name for v in d.of("Output")] if outputs is None else list(outputs)
        given = dict(parameters or {})
        num, den = d.default_resolution() if time_res is None else time_res
        self.period_s = num / den
        self._cfg(P.CFG_time_res(self.seq, self.dcp_id, num, den), timeout_s)
        self.params = {}
        for v in d.variables:
            if v.causality not in ("Parameter", "StructuralParameter"):
                continue
            if v.name not in given and v.causality == "Parameter":
                continue
            count = count_of(d.dimensions(v, self.params)) if v.dimensions else 1
            value = given.pop(v.name) if v.name in given else (v.start[0] if count == 1 else
                                                                 _broadcast(v.start, count))
            value = check_value(v.data_type, value, count)
            payload = PayloadCodec(((v.data_type, count),)).encode([value])
            self._cfg(P.CFG_parameter(self.seq, self.dcp_id, v.value_reference, v.data_type, payload), timeout_s)
            self.params[v.value_reference] = value
        if given:
            raise DcpError(f"parameters {sorted(given)} are not parameters of {d.name!r}")
        in_layout = []
        if self.input_names:
            self._cfg(P.CFG_scope(self.seq, self.dcp_id, IN_DATA_ID, Scope.Initialization_Run_NonRealTime), timeout_s)
            for pos, name in enumerate(self.input_names):
                v = self._var(name, "Input")
                self._cfg(P.CFG_input(self.seq, self.dcp_id, IN_DATA_ID, pos, v.value_reference, v.data_type),
                          timeout_s)
                in_layout.append((v.data_type, self._count(v)))
                self.inputs[name] = v.start[0] if self._count(v) == 1 else _broadcast(v.start, self._count(v))
            ip, port = self._input_address()
            self._cfg(P.CFG_source_network_information(self.seq, self.dcp_id, IN_DATA_ID, TransportProtocol.UDP_IPv4,
                                                       port, P.ip_to_u32(ip)), timeout_s)
        out_layout = []
        if self.output_names:
            self._cfg(P.CFG_scope(self.seq, self.dcp_id, OUT_DATA_ID, Scope.Initialization_Run_NonRealTime), timeout_s)
            for pos, name in enumerate(self.output_names):
                v = self._var(name, "Output")
                self._cfg(P.CFG_output(self.seq, self.dcp_id, OUT_DATA_ID, pos, v.value_reference), timeout_s)
                out_layout.append((v.data_type, self._count(v)))
            self._cfg(P.CFG_steps(self.seq, self.dcp_id, steps, OUT_DATA_ID), timeout_s)
            self._cfg(P.CFG_target_network_information(self.seq, self.dcp_id, OUT_DATA_ID, TransportProtocol.UDP_IPv4,
                                                       self.port, P.ip_to_u32(self._own_ip())), timeout_s)
        self._in_codec = PayloadCodec(in_layout) if in_layout else None
        self._out_codec = PayloadCodec(out_layout) if out_layout else None
        for codec, what in ((self._in_codec, "inputs"), (self._out_codec, "outputs")):
            if codec is not None and codec.size is not None and 5 + codec.size > MAX_PDU:
                raise DcpError(f"the {what} need a {5 + codec.size}-byte DAT_input_output, more than {MAX_PDU}")
        self.period_s *= steps

    def _var(self, name, causality):
        try:
            v = self.description.variable(name)
        except KeyError as exc:
            raise DcpError(str(exc.args[0])) from None
        if v.causality != causality:
            raise DcpError(f"variable {name!r} of {self.description.name!r} is an {v.causality}, not an {causality}")
        return v

    def _count(self, v):
        return count_of(self.description.dimensions(v, self.params)) if v.dimensions else 1

    def _input_address(self):
        """Where the slave receives our inputs: its control port if its DAT_input_output ports allow it."""
        d = self.description
        ip = self.slave[0]
        ports = d.io_ports
        if ports is None:
            raise DcpError(f"slave description {d.name!r} declares no DAT_input_output ports for inputs")
        if ports.host:
            try:
                ip = socket.gethostbyname(ports.host)
            except OSError:
                pass
        if self.slave[1] in ports:
            return ip, self.slave[1]
        candidates = sorted(ports.ports) + [lo for lo, _ in sorted(ports.ranges)]
        if not candidates:
            raise DcpError(f"slave description {d.name!r} offers no DAT_input_output port")
        return ip, candidates[0]

    def _own_ip(self):
        if self.host != "0.0.0.0":
            return self.host
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            probe.connect(self.slave)
            return probe.getsockname()[0]
        finally:
            probe.close()

    # ------------------------------------------------------------------ data
    def send_inputs(self, values=None):
        """Send one DAT_input_output with the inputs (``values`` by name update the last ones sent)."""
        if self._in_codec is None:
            if values:
                raise DcpError("no inputs are configured (configure_data) to send")
            return
        if values:
            for name, v in values.items():
                if name not in self.inputs:
                    raise DcpError(f"{name!r} is not a configured input of {self.description.name!r}")
                self.inputs[name] = v
        payload = self._in_codec.encode([self.inputs[n] for n in self.input_names])
        seq = self._data_seq_out
        self._data_seq_out = (seq + 1) & _U16
        self._send(P.DAT_input_output(seq, IN_DATA_ID, payload), self._input_address())
        self.counters["data_out"] += 1

    def step(self, inputs=None, steps=1, timeout_s=None):
        """One non-real-time lockstep step: the inputs, STC_do_step, STC_send_outputs; the outputs by name.

        The whole step is bounded by ``timeout_s`` (default the master's); DcpTimeout names the PDU
        and the state awaited.
        """
        if self.op_mode is not OpMode.NRT or self.state not in (State.RUNNING, State.SYNCHRONIZED,
                                                                State.SYNCHRONIZING):
            raise DcpError(f"step() needs a slave RUNNING in NRT mode; it is {self.state.name} "
                           f"({'not registered' if self.op_mode is None else self.op_mode.name})")
        deadline = self._clock() + (self.timeout_s if timeout_s is None else timeout_s)
        self.send_inputs(inputs)
        before = self.state
        self._command(P.STC_do_step(self.seq, self.dcp_id, self.state, steps), State.COMPUTED, deadline=deadline)
        received = self.outputs_received
        self._command(P.STC_send_outputs(self.seq, self.dcp_id, self.state), before, deadline=deadline,
                      extra=(lambda: self._out_codec is None or self.outputs_received > received, "its outputs"))
        self.counters["steps"] += 1
        return dict(self.outputs)

    def next_outputs(self, timeout_s=None):
        """Wait for the next output PDU (soft real time); its values by name.

        DcpTimeout if none comes; DcpError if the slave goes to ERROR_HANDLING / ERROR_RESOLVED.
        """
        received = self.outputs_received
        deadline = self._clock() + (self.timeout_s if timeout_s is None else timeout_s)

        def arrived():
            self.check_running()
            return self.outputs_received > received

        self._wait(arrived, deadline, "output DAT_input_output")
        return dict(self.outputs)

    def check_running(self):
        """DcpError if the slave has notified ERROR_HANDLING or ERROR_RESOLVED (soft real time: its step failed)."""
        if self.state in (State.ERROR_HANDLING, State.ERROR_RESOLVED):
            raise DcpError(f"slave {self._who()} went to {self.state.name}{self._error_detail()}")

    def receive(self, duration_s):
        """Process whatever arrives for ``duration_s`` seconds (soft real time); returns outputs taken.

        ``receive(0)`` takes what is waiting without waiting.
        """
        before = self.outputs_received
        end = self._clock() + duration_s
        while True:
            left = end - self._clock()
            self._pump(max(0.0, left))
            if left <= 0:
                break
        return self.outputs_received - before

    # ------------------------------------------------------------------ machinery
    def _next_seq(self):
        seq = self.seq
        self.seq = (seq + 1) & _U16
        return seq

    def _send(self, pdu, addr=None):
        data = P.encode(pdu)
        try:
            self.sock.sendto(data, self.slave if addr is None else addr)
        except OSError as exc:
            raise DcpError(f"cannot send {pdu.type_id.name} to the slave at {self.slave[0]}:{self.slave[1]}: "
                           f"{exc}") from None
        self.counters["sent"] += 1

    def _cfg(self, pdu, timeout_s):
        if self.state is not State.CONFIGURATION:
            raise DcpError(f"{pdu.type_id.name} needs the slave in CONFIGURATION; it is {self.state.name}")
        self._request(pdu, timeout_s)

    def _request(self, pdu, timeout_s=None, deadline=None):
        """Send a request and return its response PDU (RSP_ack/state_ack/error_ack/log_ack)."""
        # a Ctrl-C may end this call anywhere, also between the send and the wait (orchestrator/session/stops.py):
        # one that came there was only noted, and the wait then ran into its timeout
        _comanip_interruptible_wait = True  # noqa: F841
        seq = self._next_seq()
        if pdu.pdu_seq_id != seq:
            pdu = pdu._replace(pdu_seq_id=seq)
        if deadline is None:
            deadline = self._clock() + (self.timeout_s if timeout_s is None else timeout_s)
        self._responses.clear()
        self._awaited = seq
        self._send(pdu)
        rsp = self._wait(lambda: self._responses.get(seq), deadline, f"response to {pdu.type_id.name} (seq {seq})")
        if rsp.type_id == PduType.RSP_nack:
            error = _error_name(rsp.error_code)
            state = getattr(pdu, "state_id", None)
            sent_in = "" if state is None else f", state_id {State(state).name}"
            raise DcpError(f"slave {self._who()} refused {pdu.type_id.name} (seq {seq}{sent_in}; slave state "
                           f"{self.state.name}): RSP_nack {error}, expects seq {rsp.exp_seq_id}")
        return rsp

    def _command(self, pdu, state, timeout_s=None, deadline=None, extra=None):
        """A state command: its RSP_ack, then the notification of ``state`` (and ``extra``'s condition)."""
        _comanip_interruptible_wait = True  # noqa: F841 - a Ctrl-C may end this call (see _request)
        if deadline is None:
            deadline = self._clock() + (self.timeout_s if timeout_s is None else timeout_s)
        if len(self.states) > 4096:  # a long run: keep the recent history only
            del self.states[:-64]
        mark = len(self.states)
        self._request(pdu, deadline=deadline)
        states = self.states

        def reached():
            for s in states[mark:]:
                if s in (State.ERROR_HANDLING, State.ERROR_RESOLVED) and state not in (State.ERROR_HANDLING,
                                                                                       State.ERROR_RESOLVED):
                    raise DcpError(f"slave {self._who()} went to {s.name} after {pdu.type_id.name} "
                                   f"(seq {pdu.pdu_seq_id}){self._error_detail()}")
            if state not in states[mark:]:
                return False
            return extra is None or extra[0]()

        what = f"state {state.name} after {pdu.type_id.name}"
        if extra is not None:
            what += f" and {extra[1]}"
        self._wait(reached, deadline, what)

    def _error_detail(self):
        try:
            return f"; INF_error: {self.query_error(timeout_s=min(self.timeout_s, 0.5)).name}"
        except DcpError:
            return ""

    def _who(self):
        return f"{self.description.name!r} at {self.slave[0]}:{self.slave[1]}"

    def _wait(self, condition, deadline, what):
        _comanip_interruptible_wait = True  # noqa: F841 - a Ctrl-C may end this wait (orchestrator/session/stops.py)
        clock = self._clock
        spin_until = clock() + self.spin_s
        while True:
            result = condition()
            if result:
                return result
            now = clock()
            if now >= deadline:
                raise DcpTimeout(f"no {what} from slave {self._who()} within the timeout "
                                 f"(last state notified: {self.state.name})")
            if now < spin_until:
                if not self._pump(0):
                    os.sched_yield()
            else:
                self._pump(deadline - now)

    def _pump(self, wait_s):
        """Take every datagram waiting (after up to ``wait_s`` for the first); True if any came."""
        if wait_s > 0 and not self._poll.poll(wait_s * 1e3):
            return False
        got = False
        rx = self._rx
        while True:
            try:
                n, addr = self.sock.recvfrom_into(rx)
            except (BlockingIOError, InterruptedError):
                return got
            except OSError:  # an ICMP error report (port unreachable): the slave is not there (yet)
                return got
            got = True
            self.counters["received"] += 1
            if addr[0] != self.slave[0] or addr[1] != self.slave[1]:
                self.counters["wrong_peer"] += 1
                continue
            try:
                pdu = P.decode(memoryview(rx)[:n], accept=_MASTER_ACCEPTS)
            except P.Malformed as m:
                self.counters[m.reason] += 1
                continue
            self._take(pdu)

    def _take(self, pdu):
        t = pdu.type_id
        if t == PduType.DAT_input_output:
            self._take_data(pdu)
            return
        if pdu.sender != self.dcp_id:
            self.counters["wrong_sender"] += 1
            return
        if t == PduType.NTF_state_changed:
            self.counters["notifications"] += 1
            self.state = State(pdu.state_id)
            self.states.append(self.state)
            return
        if t == PduType.NTF_log:
            return
        if pdu.resp_seq_id != self._awaited:
            self.counters["stale_response"] += 1
            return
        self.counters["nacks" if t == PduType.RSP_nack else "acks"] += 1
        self._responses[pdu.resp_seq_id] = pdu
        self._awaited = None

    def _take_data(self, pdu):
        if pdu.data_id != OUT_DATA_ID or self._out_codec is None:
            self.counters["unknown_data_id"] += 1
            return
        try:
            values = self._out_codec.decode(pdu.payload)
        except ValueError:
            self.counters["data_bad_length"] += 1
            return
        diff = 1
        if self.output_seq is not None:
            diff = (pdu.pdu_seq_id - self.output_seq) & _U16
            if diff == 0 or diff >= 0x8000:
                self.counters["stale_data"] += 1
                return
            if diff != 1:
                self.counters["data_gaps"] += 1
        self.output_seq = pdu.pdu_seq_id
        self._out_slot += diff
        self.outputs_received += 1
        self.counters["data_in"] += 1
        self.outputs = dict(zip(self.output_names, values))
        if self.op_mode is OpMode.SRT and self.period_s:
            now = self._clock()
            if self._srt_anchor is None:
                self._srt_anchor = (now, self._out_slot)
            else:
                t0, n0 = self._srt_anchor
                late = now - (t0 + (self._out_slot - n0) * self.period_s)
                if late > 0.5 * self.period_s:
                    self.counters["late_outputs"] += 1
                if late > self.max_late_s:
                    self.max_late_s = late

    def summary(self):
        """One line: the slave's state, steps, what was sent, received and dropped."""
        c = self.counters
        drops = {r: c[r] for r in MASTER_DROP_REASONS if c[r]}
        text = (f"DCP master for {self._who()}: slave {self.state.name}, {c['steps']} steps, {c['data_in']} outputs "
                f"({c['late_outputs']} late, max {self.max_late_s * 1e3:.2f} ms); sent {c['sent']}, received "
                f"{c['received']} (acks {c['acks']}, nacks {c['nacks']}, notifications {c['notifications']})")
        return text + "; dropped: " + (", ".join(f"{k} {v}" for k, v in drops.items()) if drops else "none")


_MASTER_ACCEPTS = frozenset(t for t in PduType if 0xB0 <= t)


def _broadcast(start, count):
    return tuple(start) if len(start) == count else (start[0],) * count


def _error_name(code):
    try:
        return Error(code).name
    except ValueError:
        return f"0x{code:04X}"

