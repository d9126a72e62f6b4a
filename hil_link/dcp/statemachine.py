"""The DCP slave state machine, as DCPLib implements it, without sockets (``docs/dcp-profile.md`` §5).

``SlaveCore(description, step)`` takes one datagram at a time (``handle(data, source)``) and returns
the datagrams to send, each with its destination; ``tick(now)`` runs the soft-real-time steps that
are due.  ``Slave`` (``slave.py``) puts it on UDP sockets.

Checks run in DCPLib's order, and each failure gets DCPLib's answer:

1. type: a PDU a slave does not take (responses, notifications, unknown types) is dropped;
2. receiver (not in ALIVE): a PDU for another slave id is dropped; DAT for an unconfigured data id too;
3. sequence id (not in ALIVE): it must be the last accepted + 1, else RSP_nack INVALID_SEQUENCE_ID
   carrying the expected id; an accepted id is consumed even if a later check fails;
4. STC_do_step outside NRT: NOT_SUPPORTED_PDU; CFG_logging/INF_log without logging: NOT_SUPPORTED_PDU;
5. length: INVALID_LENGTH (DAT with a wrong length: dropped);
6. state: PROTOCOL_ERROR_PDU_NOT_ALLOWED_IN_THIS_STATE (DAT: dropped);
7. state_id of STC_*: INVALID_STATE_ID (STC_register's NACK names the receiver id and expects seq + 1);
8. the PDU's own semantics (UUID, op mode, version, value references, casts, ports, steps, ...).

Operating modes: NRT (STC_do_step / STC_send_outputs) and SRT (steps on the monotonic clock from
STC_run's start time); HRT is not implemented and STC_register asking for it gets INVALID_OP_MODE.

Then RSP_ack (INF_state: RSP_state_ack, INF_error: RSP_error_ack, INF_log: RSP_log_ack), and the
state changes, each notified by NTF_state_changed to the address STC_register came from.  Data
leaves, like every other PDU, from the control socket.

The step callback ``step(k, t, dt, inputs) -> outputs`` gets the number ``k`` of base steps done
before this one, the time ``t = k * resolution`` [s], the step ``dt = steps * resolution`` [s] and
the input values by variable name; it returns output values by name (outputs it leaves out keep
their values).  An exception in it takes the slave to ERROR_HANDLING and then ERROR_RESOLVED, as
DCPLib's error path does; the master can read PROTOCOL_ERROR_GENERIC with INF_error and
STC_reset or STC_deregister.

Standard library only.
"""

import time

from . import pdu as P
from .constants import DataType, Error, LogMode, OpMode, PduType, Scope, State, TransportProtocol
from .values import SIZES, PayloadCodec, cast_allowed, check_value, count_of

__all__ = ["SlaveCore", "ALLOWED", "SLAVE_DROP_REASONS", "default_value"]

T = PduType
S = State

# which PDUs each state takes (DCPLib's stateChangePossible table); anything else is refused
_DATA = {T.DAT_input_output, T.DAT_parameter}
_INF = {T.INF_state, T.INF_log}
ALLOWED = {
    S.ALIVE: {T.STC_register, T.INF_state},
    S.CONFIGURATION: {T.STC_deregister, T.STC_prepare, T.INF_state, T.INF_log, T.CFG_steps, T.CFG_time_res,
                      T.CFG_input, T.CFG_output, T.CFG_clear, T.CFG_target_network_information,
                      T.CFG_source_network_information, T.CFG_tunable_parameter, T.CFG_parameter,
                      T.CFG_param_network_information, T.CFG_logging, T.CFG_scope},
    S.PREPARING: {T.STC_stop} | _INF,
    S.PREPARED: {T.STC_configure, T.STC_stop} | _INF,
    S.CONFIGURING: {T.STC_stop} | _INF,
    S.CONFIGURED: {T.STC_initialize, T.STC_stop, T.STC_run} | _INF | _DATA,
    S.INITIALIZING: {T.STC_stop} | _INF | _DATA,
    S.INITIALIZED: {T.STC_send_outputs, T.STC_stop} | _INF | _DATA,
    S.SENDING_I: {T.STC_stop} | _INF | _DATA,
    S.SYNCHRONIZING: {T.STC_do_step, T.STC_stop} | _INF | _DATA,
    S.SYNCHRONIZED: {T.STC_run, T.STC_do_step, T.STC_stop} | _INF | _DATA,
    S.RUNNING: {T.STC_do_step, T.STC_stop} | _INF | _DATA,
    S.COMPUTING: {T.STC_stop} | _INF | _DATA,
    S.COMPUTED: {T.STC_send_outputs, T.STC_stop} | _INF | _DATA,
    S.SENDING_D: {T.STC_stop} | _INF | _DATA,
    S.STOPPING: _INF | _DATA,
    S.STOPPED: {T.STC_deregister, T.STC_reset} | _INF | _DATA,
    S.ERROR_HANDLING: {T.INF_error} | _INF | _DATA,
    S.ERROR_RESOLVED: {T.STC_reset, T.STC_deregister, T.INF_error} | _INF | _DATA,
}

SLAVE_DROP_REASONS = P.DROP_REASONS + (
    "wrong_receiver",  # a request for another slave id
    "unknown_data_id",  # DAT for a data id / param id no input / tunable parameter is configured for
    "data_not_allowed",  # DAT in a state that does not take data
    "data_bad_length",  # DAT whose payload does not match the configured inputs
    "stale_data",  # DAT with a sequence id not newer than the last one taken for its data id
    "foreign_source",  # during a session, a PDU not from the master's address and port (master_only)
)

_U16 = 0xFFFF


def default_value(dtype, count=1):
    """The value a variable without start value has: zeros, "" or b""."""
    if dtype is DataType.string:
        v = ""
    elif dtype is DataType.binary:
        v = b""
    elif dtype in (DataType.float32, DataType.float64):
        v = 0.0
    else:
        v = 0
    return v if count == 1 else (v,) * count


def _start_value(var, count):
    if var.start is None:
        return default_value(var.data_type, count)
    if count == 1:
        return var.start[0]
    if len(var.start) == count:
        return tuple(var.start)
    return (var.start[0],) * count


class SlaveCore:
    """One DCP slave's protocol logic.

    Parameters
    ----------
    description : dcpx.SlaveDescription
        What the slave is (UUID, op modes, resolutions, ports, variables).
    step : callable
        ``step(k, t, dt, inputs) -> outputs`` (see the module docstring); t and dt in seconds.
    initialize : callable, optional
        ``initialize(inputs) -> outputs`` for STC_initialize (initial outputs); default: none.
    configure : callable, optional
        ``configure(parameters)`` at STC_configure, with the parameter values by name.
    mono, wall : callables, optional
        Monotonic and Unix clocks [s] (tests replace them).
    master_timeout_s : float, optional
        Not DCP: a master from which nothing has come (no request, no data) for longer than this [s]
        is taken as vanished; ``check_master`` then ends its session (``abandon``, back to ALIVE),
        counted in ``masters_vanished``.  None: a session waits for its master for ever (DCP).
    takeover : bool
        Not DCP: a valid STC_register (our UUID, state_id ALIVE) during a session is taken, ending
        that session first (``abandon``, as if the slave had been restarted), when it comes from the
        master's own address (the master started again on its fixed port: ``reregisters``) or when
        the master is vanished (silent for longer than ``master_timeout_s``: ``takeovers``).  From
        another address while the master is still heard from it is refused with RSP_nack
        PROTOCOL_ERROR_PDU_NOT_ALLOWED_IN_THIS_STATE without consuming a sequence id
        (``takeovers_refused``): no local process ends or disturbs a live session that way.
    master_only : bool
        Not DCP: while a session is on, every PDU that does not come from the registered master's address
        and port (the ``source`` of its STC_register) is dropped unanswered, counted in ``foreign_source``:
        no answer reveals the session's receiver or sequence ids, no request or data of another process
        consumes a sequence id, sets an input or counts as the master heard from (``master_timeout_s``).
        (The takeover STC_register above is the one exception, answered with the PDU's own ids.)

    Attributes
    ----------
    state : State
    counters : dict
        received, sent, acks, nacks, notifications, steps, data_in, data_out, data_gaps, late_steps
        and one entry per drop reason (``SLAVE_DROP_REASONS``).
    nacks_by_error : dict
        Error name -> number of RSP_nack sent with it.
    max_late_s : float
        Largest lateness of a soft-real-time step [s].
    fault : str or None
        Why the slave went to ERROR_HANDLING.
    """

    def __init__(self, description, step, *, initialize=None, configure=None, mono=time.monotonic, wall=time.time,
                 takeover=False, master_timeout_s=None, master_only=False):
        self.description = description
        self.master_only = master_only
        self._step_fn = step
        self._initialize_fn = initialize
        self._configure_fn = configure
        self._mono = mono
        self._wall = wall
        self._uuid = P.uuid_bytes(description.uuid)
        self._vars = {v.value_reference: v for v in description.variables}
        self._logging = description.has_log and (description.capability("canProvideLogOnRequest")
                                                 or description.capability("canProvideLogOnNotification"))
        self.takeover = takeover
        if master_timeout_s is not None and not master_timeout_s > 0:
            raise ValueError(f"master_timeout_s = {master_timeout_s!r}: must be > 0 s (or None)")
        self.master_timeout_s = master_timeout_s
        self.master_heard = None  # monotonic time of the last datagram from the master (or data it sent)
        self.counters = dict.fromkeys(("received", "sent", "acks", "nacks", "notifications", "steps", "data_in",
                                       "data_out", "data_gaps", "late_steps", "takeovers", "reregisters",
                                       "takeovers_refused", "masters_vanished"), 0)
        self.counters.update(dict.fromkeys(SLAVE_DROP_REASONS, 0))
        self.nacks_by_error = {}
        self.max_late_s = 0.0
        self.state = S.ALIVE
        self.dcp_id = 0
        self.op_mode = OpMode.HRT
        self.master = None  # where STC_register came from: notifications go there
        self.error_code = Error.NONE
        self.fault = None
        self.abandoned = None
        self._last_seq = 0
        self._register_seq = 0
        self._run_exit = S.RUNNING
        self._out = []
        self.next_tick = None  # monotonic time of the next soft-real-time step, None when not running
        self._tick_origin = 0.0
        self._tick_n = 0
        self.listen = set()  # (ip, port) the runner must receive data on, besides the control socket
        self.listen_generation = 0
        self._clear_config()

    # ------------------------------------------------------------------ configuration state
    def _clear_config(self):
        self.inputs = {}  # data_id -> {pos: (vr, source type)}
        self.outputs = {}  # data_id -> {pos: vr}
        self.tunables = {}  # param_id -> {pos: (vr, source type)}
        self.steps = {}  # data_id -> steps
        self.scopes = {}  # data_id -> Scope
        self.source_net = {}  # data_id -> (ip, port) the slave receives on
        self.target_net = {}  # data_id -> (ip, port) the slave sends to
        self.param_net = {}  # param_id -> (ip, port)
        num_den = None
        for r in self.description.resolutions:
            if r.fixed:
                num_den = (r.numerator, r.denominator)
                break
        if num_den is None:
            for r in self.description.resolutions:
                if r.recommended:
                    num_den = (r.numerator, r.denominator)
                    break
        self.time_res = num_den  # (numerator, denominator) or None until CFG_time_res
        self._fixed_res = num_den is not None and any(r.fixed for r in self.description.resolutions)
        self._fixed_nrt_steps = 0
        self.values = {}
        self._params = {}  # structural parameter values set by CFG_parameter: vr -> value
        for v in self.description.variables:
            if v.causality == "StructuralParameter":
                self.values[v.value_reference] = _start_value(v, 1)
        for v in self.description.variables:
            if v.causality != "StructuralParameter":
                self.values[v.value_reference] = _start_value(v, self._count(v))
        self._in_codecs = {}
        self._out_codecs = {}
        self._param_codecs = {}
        self._data_seq_in = {}
        self._data_seq_out = {}
        self._counters_srt = {}
        self.k = 0
        if self.listen:
            self.listen = set()
            self.listen_generation += 1

    def _count(self, var):
        if not var.dimensions:
            return 1
        return count_of(self.description.dimensions(var, self.values))

    @property
    def resolution_s(self):
        """The configured time resolution [s] (None before one is known)."""
        return None if self.time_res is None else self.time_res[0] / self.time_res[1]

    # ------------------------------------------------------------------ output helpers
    def _send(self, pdu, addr):
        if addr is None:
            return
        self._out.append((P.encode(pdu), addr))
        self.counters["sent"] += 1

    def _ack(self, seq, addr):
        self.counters["acks"] += 1
        self._send(P.RSP_ack(seq, self.dcp_id), addr)

    def _nack(self, seq, error, addr, sender=None, exp=None):
        self.counters["nacks"] += 1
        name = Error(error).name
        self.nacks_by_error[name] = self.nacks_by_error.get(name, 0) + 1
        if exp is None:
            exp = (self._last_seq + 1) & _U16
        self._send(P.RSP_nack(seq, self.dcp_id if sender is None else sender, exp, error), addr)

    def _set_state(self, state):
        self.state = state
        self.counters["notifications"] += 1
        self._send(P.NTF_state_changed(self.dcp_id, state), self.master)

    # ------------------------------------------------------------------ entry points
    def handle(self, data, source, now=None):
        """Process one datagram from ``source`` (host, port) at monotonic time ``now`` [s] (default: the clock's);
        returns [(bytes, (host, port)), ...] to send."""
        self._out = []
        self.counters["received"] += 1
        if now is None:
            now = self._mono()
        try:
            pdu = P.decode(data)
        except P.Malformed as m:
            if m.header is not None:
                self._bad_length_request(m, source)
            else:
                self.counters[m.reason] += 1
            return self._out
        ptype = pdu.type_id
        if (self.takeover and ptype == T.STC_register and self.state is not S.ALIVE
                and pdu.slave_uuid == self._uuid and pdu.state_id == S.ALIVE):
            who = f"{source[0]}:{source[1]}"
            if source == self.master:  # the master itself, started again on its fixed port
                self.counters["reregisters"] += 1
                self.abandon(f"STC_register again from the master's address {who}")
            elif self.master_vanished(now):
                self.counters["takeovers"] += 1
                self.abandon(f"STC_register from {who}, the master silent for {now - self.master_heard:.3g} s")
            else:  # a live master keeps its session, its sequence ids untouched (DCP would consume one)
                self.counters["takeovers_refused"] += 1
                self._nack(pdu.pdu_seq_id, Error.PROTOCOL_ERROR_PDU_NOT_ALLOWED_IN_THIS_STATE, source,
                           sender=pdu.receiver, exp=(pdu.pdu_seq_id + 1) & _U16)
                return self._out
        if self.master_only and self.state is not S.ALIVE and self.master is not None and source != self.master:
            self.counters["foreign_source"] += 1  # not the master's: dropped, unanswered, not "heard from"
            return self._out
        if source == self.master:
            self.master_heard = now
        if ptype in _DATA:
            taken = self.counters["data_in"]
            self._data(pdu)
            if self.counters["data_in"] != taken and self.state is not S.ALIVE and not self.master_only:
                self.master_heard = now  # data the master configured (perhaps from another socket of its)
        elif ptype < 0x90:
            self._request(pdu, source)
            if ptype == T.STC_register and self.master == source:
                self.master_heard = now
        else:
            self.counters["unexpected"] += 1
        return self._out

    def master_vanished(self, now=None):
        """True if a session is on and nothing has come from its master for longer than ``master_timeout_s``."""
        if self.master_timeout_s is None or self.state is S.ALIVE or self.master_heard is None:
            return False
        return (self._mono() if now is None else now) - self.master_heard > self.master_timeout_s

    def check_master(self, now=None):
        """End the session of a vanished master (``master_vanished``): back to ALIVE, counted in
        ``masters_vanished``.  Returns the reason (and keeps it in ``abandoned``), or None if the master is there."""
        now = self._mono() if now is None else now
        if not self.master_vanished(now):
            return None
        silent = now - self.master_heard
        self.counters["masters_vanished"] += 1
        master = self.master
        self.abandon(f"the master {master[0]}:{master[1]} sent nothing for {silent:.3g} s "
                     f"(more than master_timeout_s = {self.master_timeout_s:g} s)")
        return self.abandoned

    def tick(self, now=None):
        """Run the soft-real-time steps due at monotonic time ``now``; returns the datagrams to send."""
        self._out = []
        if now is None:
            now = self._mono()
        period = self.resolution_s
        while self.next_tick is not None and now >= self.next_tick:
            late = now - self.next_tick
            if late > 0.5 * period:
                self.counters["late_steps"] += 1
            if late > self.max_late_s:
                self.max_late_s = late
            self._realtime_step()
            if self.next_tick is not None:
                self._tick_n += 1  # step n is due at origin + n * period: no running sum of periods
                self.next_tick = self._tick_origin + self._tick_n * period
        return self._out

    def fail(self, error, text):
        """Go to ERROR_HANDLING and then ERROR_RESOLVED with ``error`` (e.g. a port could not be opened).

        Returns the notifications to send (also left in the list the current ``handle``/``tick`` returns).
        """
        self.error_code = Error(error)
        self.fault = text
        self.next_tick = None
        self._set_state(S.ERROR_HANDLING)
        self._set_state(S.ERROR_RESOLVED)
        return self._out

    def abandon(self, reason=None):
        """Drop the current master's session and go back to ALIVE without notifying it (it is gone).

        The configuration is cleared as by STC_deregister; ``abandoned`` keeps the reason.
        """
        self.abandoned = reason
        self.op_mode = OpMode.HRT
        self.next_tick = None
        self.error_code = Error.NONE
        self.fault = None
        self._clear_config()
        if self.listen:
            self.listen = set()
            self.listen_generation += 1
        self.state = S.ALIVE
        self.dcp_id = 0
        self._last_seq = 0
        self.master = None
        self.master_heard = None

    # ------------------------------------------------------------------ requests
    def _precheck(self, ptype, seq, receiver):
        """Steps 2-4 of the checks: False if dropped; else the error found (Error.NONE if none)."""
        if self.state is not S.ALIVE and receiver != self.dcp_id:
            self.counters["wrong_receiver"] += 1
            return False
        error = Error.NONE
        if self.state is not S.ALIVE:
            if seq == (self._last_seq + 1) & _U16:
                self._last_seq = seq
            else:
                error = Error.INVALID_SEQUENCE_ID
        if error is Error.NONE and ptype == T.STC_do_step and self.op_mode is not OpMode.NRT:
            error = Error.NOT_SUPPORTED_PDU
        if error is Error.NONE and ptype in (T.CFG_logging, T.INF_log) and not self._logging:
            error = Error.NOT_SUPPORTED_PDU
        return error

    def _bad_length_request(self, m, source):
        ptype, seq, receiver = m.header
        self.counters[m.reason] += 1
        error = self._precheck(ptype, seq, receiver)
        if error is False:
            return
        self._nack(seq, Error.INVALID_LENGTH if error is Error.NONE else error, source)

    def _request(self, pdu, source):
        ptype = pdu.type_id
        seq = pdu.pdu_seq_id
        error = self._precheck(ptype, seq, pdu.receiver)
        if error is False:
            return
        if error is Error.NONE and ptype == T.CFG_parameter:
            error = self._check_parameter_length(pdu)
        if error is Error.NONE and ptype not in ALLOWED[self.state]:
            error = Error.PROTOCOL_ERROR_PDU_NOT_ALLOWED_IN_THIS_STATE
        if error is Error.NONE and hasattr(pdu, "state_id") and pdu.state_id != self.state:
            if ptype == T.STC_register:  # DCPLib answers with the receiver id it was asked for, expecting seq + 1
                self._nack(seq, Error.INVALID_STATE_ID, source, sender=pdu.receiver, exp=(seq + 1) & _U16)
                return
            error = Error.INVALID_STATE_ID
        if error is not Error.NONE:
            self._nack(seq, error, source)
            return
        if ptype == T.INF_state:
            sender = pdu.receiver if self.state is S.ALIVE else self.dcp_id
            self._send(P.RSP_state_ack(seq, sender, self.state), source)
            return
        if ptype == T.INF_error:
            self._send(P.RSP_error_ack(seq, self.dcp_id, self.error_code), source)
            return
        error = self._semantics(pdu)
        if ptype == T.STC_register:
            if error is Error.NONE:
                self.counters["acks"] += 1
                self._send(P.RSP_ack(seq, pdu.receiver), source)
                self._register(pdu, source)
            else:
                self._nack(seq, error, source, sender=pdu.receiver, exp=(seq + 1) & _U16)
            return
        if error is not Error.NONE:
            self._nack(seq, error, source)
            return
        if ptype == T.INF_log:
            self._send(P.RSP_log_ack(seq, self.dcp_id, b""), source)  # this slave keeps no log entries
            return
        self._ack(seq, source)
        self._apply(pdu)

    def _check_parameter_length(self, pdu):
        src = pdu.source_data_type
        if src in (DataType.string, DataType.binary):
            if len(pdu.configuration) < 4:
                return Error.INVALID_LENGTH
            n = int.from_bytes(pdu.configuration[:4], "little")
            return Error.NONE if len(pdu.configuration) == 4 + n else Error.INVALID_LENGTH
        try:
            size = SIZES[DataType(src)]
        except (KeyError, ValueError):
            return Error.INVALID_SOURCE_DATA_TYPE
        var = self._vars.get(pdu.parameter_vr)
        count = self._count(var) if var is not None else 1
        return Error.NONE if len(pdu.configuration) == count * size else Error.INVALID_LENGTH

    # ------------------------------------------------------------------ semantic checks (step 8)
    def _semantics(self, pdu):
        t = pdu.type_id
        d = self.description
        if t == T.STC_register:
            if bytes(pdu.slave_uuid) != self._uuid:
                return Error.INVALID_UUID
            mode = pdu.op_mode  # HRT is not implemented: refused even if the description names it
            if not ((mode == OpMode.SRT and d.soft_real_time) or (mode == OpMode.NRT and d.non_real_time is not None)):
                return Error.INVALID_OP_MODE
            if pdu.major_version != d.major:
                return Error.INVALID_MAJOR_VERSION
            if pdu.minor_version != d.minor:
                return Error.INVALID_MINOR_VERSION
            return Error.NONE
        if t == T.STC_prepare:
            return self._check_complete()
        if t == T.STC_run:
            if self.op_mode is not OpMode.NRT and 0 < pdu.start_time < int(self._wall()):
                return Error.INVALID_START_TIME
            return Error.NONE
        if t == T.STC_do_step:
            n = d.non_real_time
            error = Error.NONE
            ok = n is not None and (pdu.steps == n.default_steps if n.fixed_steps
                                    else (n.min_steps or 1) <= pdu.steps <= (n.max_steps or 0))
            if not ok:
                error = Error.INVALID_STEPS
            if not d.capability("canHandleVariableSteps"):
                if self._fixed_nrt_steps and self._fixed_nrt_steps != pdu.steps:
                    error = error if error is not Error.NONE else Error.NOT_SUPPORTED_VARIABLE_STEPS
                elif not self._fixed_nrt_steps:
                    self._fixed_nrt_steps = pdu.steps
            return error
        if t == T.INF_log:
            return Error.NONE if pdu.log_category in d.log_categories else Error.INVALID_LOG_CATEGORY
        if t == T.CFG_time_res:
            num, den = pdu.numerator, pdu.denominator
            if self._fixed_res and self.time_res[0] * den != num * self.time_res[1]:
                return Error.INVALID_TIME_RESOLUTION
            return Error.NONE if d.supports_resolution(num, den) else Error.INVALID_TIME_RESOLUTION
        if t == T.CFG_steps:
            for vr in self.outputs.get(pdu.data_id, {}).values():
                if not _steps_ok(self._vars[vr], pdu.steps):
                    return Error.INVALID_STEPS
            return Error.NONE
        if t == T.CFG_input:
            var = self._vars.get(pdu.target_vr)
            if var is None or var.causality != "Input":
                return Error.INVALID_VALUE_REFERENCE
            return Error.NONE if _cast(var.data_type, pdu.source_data_type) else Error.INVALID_SOURCE_DATA_TYPE
        if t == T.CFG_output:
            var = self._vars.get(pdu.source_vr)
            if var is None or var.causality != "Output":
                return Error.INVALID_VALUE_REFERENCE
            if pdu.data_id in self.steps and not _steps_ok(var, self.steps[pdu.data_id]):
                return Error.INVALID_STEPS
            return Error.NONE
        if t in (T.CFG_target_network_information, T.CFG_source_network_information,
                 T.CFG_param_network_information):
            if pdu.transport_protocol != TransportProtocol.UDP_IPv4:
                return Error.INVALID_TRANSPORT_PROTOCOL
            if t == T.CFG_source_network_information and (d.io_ports is None or pdu.port not in d.io_ports):
                return Error.INVALID_NETWORK_INFORMATION
            if t == T.CFG_param_network_information and (d.param_ports is None or pdu.port not in d.param_ports):
                return Error.INVALID_NETWORK_INFORMATION
            return Error.NONE
        if t == T.CFG_parameter:
            var = self._vars.get(pdu.parameter_vr)
            if var is None or var.causality not in ("Parameter", "StructuralParameter"):
                return Error.INVALID_VALUE_REFERENCE
            return Error.NONE if _cast(var.data_type, pdu.source_data_type) else Error.INVALID_SOURCE_DATA_TYPE
        if t == T.CFG_tunable_parameter:
            var = self._vars.get(pdu.parameter_vr)
            if var is None or var.causality != "Parameter":
                return Error.INVALID_VALUE_REFERENCE
            return Error.NONE if _cast(var.data_type, pdu.source_data_type) else Error.INVALID_SOURCE_DATA_TYPE
        if t == T.CFG_logging:
            if pdu.log_mode == LogMode.LOG_ON_REQUEST and not d.capability("canProvideLogOnRequest"):
                return Error.NOT_SUPPORTED_LOG_ON_REQUEST
            if pdu.log_mode == LogMode.LOG_ON_NOTIFICATION and not d.capability("canProvideLogOnNotification"):
                return Error.NOT_SUPPORTED_LOG_ON_NOTIFICATION
            if pdu.log_category != 0 and pdu.log_category not in d.log_categories:
                return Error.INVALID_LOG_CATEGORY
            if pdu.log_level > 4:
                return Error.INVALID_LOG_LEVEL
            if pdu.log_mode > 2:
                return Error.INVALID_LOG_MODE
            return Error.NONE
        if t == T.CFG_scope:
            return Error.NONE if pdu.scope <= 2 else Error.INVALID_SCOPE
        return Error.NONE

    def _check_complete(self):
        """STC_prepare: the first gap in the configuration, in DCPLib's order."""
        for table, error in ((self.inputs, Error.INCOMPLETE_CONFIG_GAP_INPUT_POS),
                             (self.outputs, Error.INCOMPLETE_CONFIG_GAP_OUTPUT_POS),
                             (self.tunables, Error.INCOMPLETE_CONFIG_GAP_TUNABLE_POS)):
            for positions in table.values():
                if sorted(positions) != list(range(len(positions))):
                    return error
        for data_id in self.inputs:
            if data_id not in self.source_net:
                return Error.INCOMPLETE_CONFIG_NW_INFO_INPUT
        for data_id in self.outputs:
            if data_id not in self.target_net:
                return Error.INCOMPLETE_CONFIG_NW_INFO_OUTPUT
        for param_id in self.tunables:
            if param_id not in self.param_net:
                return Error.INCOMPLETE_CONFIG_NW_INFO_TUNABLE
        for data_id in self.outputs:
            if data_id not in self.steps:
                return Error.INCOMPLETE_CONFIG_STEPS
        if self.time_res is None:
            return Error.INCOMPLETE_CONFIG_TIME_RESOLUTION
        for data_id in list(self.inputs) + list(self.outputs):
            if data_id not in self.scopes:
                return Error.INCOMPLETE_CONFIG_SCOPE
        return Error.NONE

    # ------------------------------------------------------------------ what accepted requests do
    def _register(self, pdu, source):
        self.dcp_id = pdu.receiver
        self.op_mode = OpMode(pdu.op_mode)
        self._register_seq = self._last_seq = pdu.pdu_seq_id
        self.master = source
        self._set_state(S.CONFIGURATION)

    def _apply(self, pdu):
        t = pdu.type_id
        if t == T.STC_deregister:
            self.op_mode = OpMode.HRT
            self.next_tick = None
            self._clear_config()
            self._set_state(S.ALIVE)
            self.dcp_id = 0
            self._last_seq = 0
        elif t == T.STC_prepare:
            self._set_state(S.PREPARING)
            self._set_state(S.PREPARED)
        elif t == T.STC_configure:
            self._configure()
        elif t == T.STC_initialize:
            self._set_state(S.INITIALIZING)
            if self._initialize_fn is not None and not self._call(self._initialize_fn, self._inputs_by_name()):
                return
            self._set_state(S.INITIALIZED)
        elif t == T.STC_run:
            self._run(pdu.start_time)
        elif t == T.STC_do_step:
            self._run_exit = self.state
            self._set_state(S.COMPUTING)
            if self._compute(pdu.steps):
                self._set_state(S.COMPUTED)
        elif t == T.STC_send_outputs:
            if self.state is S.INITIALIZED:
                self._set_state(S.SENDING_I)
                self._send_outputs(self._scope_ids(initialization=True))
                self._set_state(S.CONFIGURED)
            else:
                self._set_state(S.SENDING_D)
                self._send_outputs(self._scope_ids(initialization=False))
                self._set_state(self._run_exit)
        elif t == T.STC_stop:
            self.next_tick = None
            if self.listen:
                self.listen = set()
                self.listen_generation += 1
            self._set_state(S.STOPPING)
            self._set_state(S.STOPPED)
        elif t == T.STC_reset:
            self.error_code = Error.NONE
            self.fault = None
            self._clear_config()
            self._last_seq = self._register_seq  # DCPLib: the next id expected is the one after STC_register's
            self._set_state(S.CONFIGURATION)
        elif t == T.CFG_clear:
            self._clear_config()
            self._last_seq = self._register_seq
        elif t == T.CFG_time_res:
            self.time_res = (pdu.numerator, pdu.denominator)
        elif t == T.CFG_steps:
            self.steps[pdu.data_id] = pdu.steps
        elif t == T.CFG_input:
            self.inputs.setdefault(pdu.data_id, {})[pdu.pos] = (pdu.target_vr, DataType(pdu.source_data_type))
        elif t == T.CFG_output:
            self.outputs.setdefault(pdu.data_id, {})[pdu.pos] = pdu.source_vr
        elif t == T.CFG_tunable_parameter:
            self.tunables.setdefault(pdu.param_id, {})[pdu.pos] = (pdu.parameter_vr, DataType(pdu.source_data_type))
        elif t == T.CFG_scope:
            self.scopes[pdu.data_id] = Scope(pdu.scope)
        elif t == T.CFG_source_network_information:
            self.source_net[pdu.data_id] = (P.u32_to_ip(pdu.ip_address), pdu.port)
        elif t == T.CFG_target_network_information:
            self.target_net[pdu.data_id] = (P.u32_to_ip(pdu.ip_address), pdu.port)
        elif t == T.CFG_param_network_information:
            self.param_net[pdu.param_id] = (P.u32_to_ip(pdu.ip_address), pdu.port)
        elif t == T.CFG_parameter:
            var = self._vars[pdu.parameter_vr]
            count = self._count(var)
            codec = PayloadCodec(((var.data_type, count),))
            value = codec.decode(pdu.configuration, 0, (pdu.source_data_type,))[0]
            self.values[var.value_reference] = value
            if var.causality == "StructuralParameter":
                self._params[var.value_reference] = value
                self._resize_dependents(var.value_reference)
        # CFG_logging: accepted; this slave produces no log entries

    def _resize_dependents(self, vr):
        for v in self.description.variables:
            if any(kind == "linkedVR" and n == vr for kind, n in v.dimensions):
                self.values[v.value_reference] = _start_value(v, self._count(v))

    def _scope_ids(self, initialization):
        want = (Scope.Initialization, Scope.Initialization_Run_NonRealTime) if initialization else \
            (Scope.Run_NonRealTime, Scope.Initialization_Run_NonRealTime)
        return [d for d, s in self.scopes.items() if s in want]

    def _configure(self):
        self._set_state(S.CONFIGURING)
        self._in_codecs = {}
        for data_id, table in self.inputs.items():
            positions = [table[i] for i in range(len(table))]
            layout = [(self._vars[vr].data_type, self._count(self._vars[vr])) for vr, _ in positions]
            sources = [src for _, src in positions]
            same = all(src == t for (t, _), src in zip(layout, sources))
            self._in_codecs[data_id] = (PayloadCodec(layout), None if same else sources, [vr for vr, _ in positions])
        self._out_codecs = {}
        for data_id, table in self.outputs.items():
            vrs = [table[i] for i in range(len(table))]
            layout = [(self._vars[vr].data_type, self._count(self._vars[vr])) for vr in vrs]
            self._out_codecs[data_id] = (PayloadCodec(layout), vrs)
        self._param_codecs = {}
        for param_id, table in self.tunables.items():
            positions = [table[i] for i in range(len(table))]
            layout = [(self._vars[vr].data_type, self._count(self._vars[vr])) for vr, _ in positions]
            sources = [src for _, src in positions]
            self._param_codecs[param_id] = (PayloadCodec(layout), sources, [vr for vr, _ in positions])
        self._input_names = [(v.name, v.value_reference) for v in self.description.of("Input")]
        self._output_vrs = {v.name: (v.value_reference, v.data_type, self._count(v))
                            for v in self.description.of("Output")}
        self.listen = set(self.source_net.values()) | set(self.param_net.values())
        self.listen_generation += 1
        self.k = 0
        self._counters_srt = {d: self.steps.get(d, 1) for d in self._scope_ids(initialization=False)}
        if self._configure_fn is not None:
            params = {v.name: self.values[v.value_reference] for v in self.description.variables
                      if v.causality in ("Parameter", "StructuralParameter")}
            try:
                self._configure_fn(params)
            except Exception as exc:  # the user's code: any failure is the slave's fault, reported to the master
                self.fail(Error.PROTOCOL_ERROR_GENERIC, f"configure callback failed: {exc!r}")
                return
        self._set_state(S.CONFIGURED)

    def _run(self, start_time):
        if self.state is S.CONFIGURED:
            self._set_state(S.SYNCHRONIZING)
            if self.op_mode is OpMode.NRT:
                self._set_state(S.SYNCHRONIZED)
            else:
                delay = 0.0 if start_time == 0 else max(0.0, start_time - self._wall())
                self._tick_origin = self.next_tick = self._mono() + delay
                self._tick_n = 0
        else:  # SYNCHRONIZED -> RUNNING; a soft-real-time slave keeps its clock
            self._set_state(S.RUNNING)

    # ------------------------------------------------------------------ steps and data
    def _inputs_by_name(self):
        values = self.values
        return {name: values[vr] for name, vr in self._input_names}

    def _call(self, fn, *args):
        """Run a user callback; apply the outputs it returns.  False (and the slave in error) if it failed."""
        try:
            outputs = fn(*args)
            if outputs:
                self._set_outputs(outputs)
        except Exception as exc:  # the user's code: any failure is the slave's fault, reported to the master
            self.fail(Error.PROTOCOL_ERROR_GENERIC, f"{getattr(fn, '__name__', 'callback')} failed: {exc!r}")
            return False
        return True

    def _set_outputs(self, outputs):
        table = self._output_vrs
        values = self.values
        for name, value in outputs.items():
            try:
                vr, dtype, count = table[name]
            except KeyError:
                raise KeyError(f"{name!r} is not an output of {self.description.name!r}") from None
            values[vr] = check_value(dtype, value, count)

    def _compute(self, steps):
        res = self.resolution_s
        k = self.k
        ok = self._call(self._step_fn, k, k * res, steps * res, self._inputs_by_name())
        if ok:
            self.k = k + steps
            self.counters["steps"] += 1
        return ok

    def _realtime_step(self):
        first = self.state is S.SYNCHRONIZING
        if self.state not in (S.SYNCHRONIZING, S.SYNCHRONIZED, S.RUNNING):
            self.next_tick = None
            return
        if not self._compute(1):
            return
        due = []
        for data_id in self._counters_srt:
            self._counters_srt[data_id] -= 1
            if self._counters_srt[data_id] <= 0:
                self._counters_srt[data_id] = self.steps.get(data_id, 1)
                due.append(data_id)
        self._send_outputs(due)
        if first:
            self._set_state(S.SYNCHRONIZED)

    def _send_outputs(self, data_ids):
        values = self.values
        for data_id in data_ids:
            entry = self._out_codecs.get(data_id)
            if entry is None:
                continue
            codec, vrs = entry
            seq = self._data_seq_out.get(data_id, 0)
            self._data_seq_out[data_id] = (seq + 1) & _U16
            payload = codec.encode([values[vr] for vr in vrs])
            self.counters["data_out"] += 1
            self._send(P.DAT_input_output(seq, data_id, payload), self.target_net.get(data_id))

    def _data(self, pdu):
        is_io = pdu.type_id == T.DAT_input_output
        key = pdu.data_id if is_io else pdu.param_id
        configured = self.inputs if is_io else self.tunables
        if key not in configured:
            self.counters["unknown_data_id"] += 1
            return
        if pdu.type_id not in ALLOWED[self.state]:
            self.counters["data_not_allowed"] += 1
            return
        entry = (self._in_codecs if is_io else self._param_codecs).get(key)
        if entry is None:
            self.counters["data_not_allowed"] += 1
            return
        codec, sources, vrs = entry
        body = pdu.payload if is_io else pdu.configuration
        try:
            values = codec.decode(body, 0, sources)
        except ValueError:
            self.counters["data_bad_length"] += 1
            return
        seqs = self._data_seq_in
        skey = (is_io, key)
        last = seqs.get(skey)
        if last is not None:
            diff = (pdu.pdu_seq_id - last) & _U16
            if diff == 0 or diff >= 0x8000:
                self.counters["stale_data"] += 1
                return
            if diff != 1:
                self.counters["data_gaps"] += 1
        seqs[skey] = pdu.pdu_seq_id
        self.counters["data_in"] += 1
        for vr, v in zip(vrs, values):
            self.values[vr] = v


def _cast(target, source):
    try:
        return cast_allowed(target, DataType(source))
    except ValueError:
        return False


def _steps_ok(var, steps):
    if var.fixed_steps:
        return steps == var.default_steps
    return steps == var.default_steps or (var.min_steps is not None and var.max_steps is not None
                                          and var.min_steps <= steps <= var.max_steps)

