"""The comanip hardware-in-the-loop wire protocol, version 1: datagram codec and the host-side link.

The ComanipBridge FMU (``fmus/comanip_bridge.py``) talks to an external
controller (``comanip target``, or a real-time board) over UDP; this module is
the reference implementation of the format that ``docs/hil-protocol.md``
specifies, and both ends use it.

* Every datagram is one message: a 24-byte header (magic ``CMNP``, version,
  type, flags, total length, session, sequence number, acknowledged sequence
  number) and a fixed-size body for its type; network byte order; floats are
  IEEE-754 binary64, so values cross the link bit for bit.
* ``decode`` validates every field and raises ``Malformed(reason)``; receivers
  drop such datagrams and count them by reason (``DROP_REASONS``).
* ``Link`` is the host (bridge) side: lockstep request/reply with
  retransmission of the identical datagram until the timeout, so a lost
  datagram costs a retransmission and a dead target ends the call with a
  ``LinkError`` naming the target, the step and the time waited; it never hangs.

Standard library only, and no package-relative imports: the bridge FMU loads
this file by path from its resources (``comanip_private/hil_link/``).
"""

import math
import os
import select
import socket
import struct
import time

from ..plant.errors import Error

__all__ = [
    "MAGIC", "VERSION", "MAX_DATAGRAM", "RECV_BUFFER", "DEFAULT_PORT", "DEFAULT_TIMEOUT_S", "MAX_TIMEOUT_S",
    "RETRY_FIRST_S", "RETRY_MAX_S", "SPIN_S",
    "START", "READY", "STEP", "OUTPUT", "STOP", "ACK", "RESET", "ERROR", "TYPE_NAMES", "REQUESTS", "REPLIES",
    "HEADER", "STRUCTS", "SIZES", "ERROR_CODES", "ERROR_TEXT_BYTES", "DROP_REASONS",
    "Malformed", "LinkError", "decode", "encode", "encode_into", "error_text", "next_seq",
    "check_link_parameters", "max_start_time", "start_time_problem", "Link",
]

MAGIC = 0x434D4E50  # b"CMNP"
VERSION = 1
MAX_DATAGRAM = 512  # a receiver drops anything longer as "oversized"
RECV_BUFFER = 2048  # > MAX_DATAGRAM, so an oversized datagram is seen as such
DEFAULT_PORT = 47100
DEFAULT_TIMEOUT_S = 1.0
MAX_TIMEOUT_S = 60.0  # a longer wait for one reply is a hang, not a timeout
RETRY_FIRST_S = 0.002  # first retransmission of an unanswered request ...
RETRY_MAX_S = 0.05  # ... then doubling up to this interval, until the timeout


def _env_seconds(name, default):
    try:
        value = float(os.environ.get(name, default))
    except ValueError:
        return default
    return value if 0.0 <= value <= 1.0 else default


# A receiver waiting for a datagram first polls without sleeping this long (saves a wake-up per
# round trip); then it sleeps in poll(2).  COMANIP_HIL_SPIN_S overrides it (0: always sleep).
SPIN_S = _env_seconds("COMANIP_HIL_SPIN_S", 0.0003)

# message types
START, READY, STEP, OUTPUT, STOP, ACK, RESET, ERROR = range(1, 9)
TYPE_NAMES = {START: "START", READY: "READY", STEP: "STEP", OUTPUT: "OUTPUT", STOP: "STOP", ACK: "ACK",
              RESET: "RESET", ERROR: "ERROR"}
REQUESTS = frozenset((START, STEP, STOP, RESET))  # host -> target
REPLIES = frozenset((READY, OUTPUT, ACK, ERROR))  # target -> host

# magic u32, version u8, type u8, flags u16, length u32, session u32, seq u32, ack u32
_HEAD = "!IBBHIIII"
HEADER = struct.Struct(_HEAD)
ERROR_TEXT_BYTES = 128
_BODIES = {
    START: "IIdd",  # mode, delay_steps (the host's extra delay; was reserved 0), t_start [s], h [s] (0: not known)
    READY: "IIdddd",  # mode, p, h [s], T [s], T0 [s], Phi
    STEP: "Qdddddd",  # k, t [s], h [s], q1 [rad], q2 [rad], dq1 [rad/s], dq2 [rad/s]
    OUTPUT: "Qddddddd",  # k, tau1, tau2 [N.m], F_hat_x, F_hat_y, F_R_x, F_R_y [N], phase
    STOP: "",
    ACK: "",
    RESET: "",
    ERROR: f"IIQ{ERROR_TEXT_BYTES}s",  # code, type of the refused request, k (0 if none), UTF-8 text
}
STRUCTS = {t: struct.Struct(_HEAD + body) for t, body in _BODIES.items()}
SIZES = {t: s.size for t, s in STRUCTS.items()}

ERROR_CODES = {
    1: "UNKNOWN_SESSION",  # no such session (target restarted, or another host took over)
    2: "BAD_PARAMETER",  # START refused: the controller's parameters (with this mode) are invalid
    3: "BAD_STEP_SIZE",  # h differs from the target's sampling step
    4: "OUT_OF_SEQUENCE",  # STEP k is not the next step (last computed + 1)
    5: "BAD_TIME",  # t is not t_start + k h
    6: "CONTROLLER_FAULT",  # the controller could not compute the step (singular J, non-finite values)
    7: "CONFLICT",  # a repeated STEP k with inputs other than the ones computed
}

DROP_REASONS = (
    "oversized",  # longer than MAX_DATAGRAM
    "short",  # shorter than the header
    "bad_magic",
    "bad_version",
    "bad_type",  # unknown type
    "bad_flags",  # flags not 0
    "bad_length",  # length field != datagram size, or size != the type's size
    "bad_value",  # a field out of its range (ack in a request, non-finite time, ...)
    "unexpected",  # a valid message this receiver does not take (here, now)
    "wrong_session",
    "wrong_peer",  # target: a request for the current session from another address
    "stale",  # answers/asks for an older request or step
    "duplicate",  # host: a reply datagram already accepted
)

_U32 = 0xFFFFFFFF


class Malformed(Error, ValueError):
    """A datagram that a receiver drops; ``reason`` is one of DROP_REASONS."""

    def __init__(self, reason, detail=""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


class LinkError(Error, RuntimeError):
    """The link could not complete a request (timeout, or the target refused it); ``parameter``: the name of the
    bridge's parameter whose value it refused, if that was the reason."""

    def __init__(self, message, parameter=None):
        super().__init__(message)
        self.parameter = parameter


def next_seq(seq):
    """The sequence number after ``seq`` (u32, wrapping, 0 never used)."""
    seq = (seq + 1) & _U32
    return seq or 1


def _finite(*values):
    for v in values:
        if not math.isfinite(v):
            return False
    return True


def _check_values(mtype, session, ack, f):
    """Raise Malformed('bad_value') if a decoded field is out of its range."""
    if session == 0:
        raise Malformed("bad_value", "session 0")
    if mtype in REQUESTS and ack != 0:
        raise Malformed("bad_value", f"ack {ack} in a request")
    if mtype == START:
        mode, delay_steps, t_start, h = f
        if not _finite(t_start, h) or h < 0.0:  # mode and delay_steps: the target's parameter rules
            raise Malformed("bad_value", f"START delay_steps {delay_steps}, t_start {t_start!r}, h {h!r}")
    elif mtype == STEP:
        _, t, h = f[:3]
        if not _finite(t, h) or not h > 0.0:
            raise Malformed("bad_value", f"STEP t {t!r}, h {h!r}")
    elif mtype == READY:
        mode, p, h, T, T0, Phi = f
        if mode not in (0, 1) or p < 1 or not _finite(h, T, T0, Phi) or not h > 0.0:
            raise Malformed("bad_value", f"READY mode {mode}, p {p}, h {h!r}")
    elif mtype == OUTPUT:
        if not _finite(*f[1:]) or f[7] not in (0.0, 1.0):
            raise Malformed("bad_value", f"OUTPUT values {f[1:]!r}")
    elif mtype == ERROR:
        if f[0] == 0:
            raise Malformed("bad_value", "ERROR code 0")


def decode(buf, n, accept=None):
    """Validate the datagram ``buf[:n]``: (type, session, seq, ack, body fields); Malformed otherwise.

    ``accept``: the message types this receiver takes (others raise
    Malformed('unexpected')), e.g. REQUESTS for a target.
    """
    if n > MAX_DATAGRAM:
        raise Malformed("oversized", f"{n} bytes")
    if n < HEADER.size:
        raise Malformed("short", f"{n} bytes")
    magic, version, mtype, flags, length, session, seq, ack = HEADER.unpack_from(buf, 0)
    if magic != MAGIC:
        raise Malformed("bad_magic", f"0x{magic:08x}")
    if version != VERSION:
        raise Malformed("bad_version", str(version))
    st = STRUCTS.get(mtype)
    if st is None:
        raise Malformed("bad_type", str(mtype))
    if flags != 0:
        raise Malformed("bad_flags", str(flags))
    if length != n or n != st.size:
        raise Malformed("bad_length", f"length field {length}, datagram {n}, {TYPE_NAMES[mtype]} is {st.size}")
    if accept is not None and mtype not in accept:
        raise Malformed("unexpected", TYPE_NAMES[mtype])
    fields = st.unpack_from(buf, 0)[8:]
    _check_values(mtype, session, ack, fields)
    return mtype, session, seq, ack, fields


def encode(mtype, session, seq, ack, *fields):
    """The datagram of one message (bytes)."""
    return STRUCTS[mtype].pack(MAGIC, VERSION, mtype, 0, SIZES[mtype], session, seq, ack, *fields)


def encode_into(buf, mtype, session, seq, ack, *fields):
    STRUCTS[mtype].pack_into(buf, 0, MAGIC, VERSION, mtype, 0, SIZES[mtype], session, seq, ack, *fields)


def error_text(text):
    """``text`` as the ERROR body's fixed field: UTF-8, cut to fit on a character boundary, NUL-padded."""
    raw = text.encode("utf-8")[:ERROR_TEXT_BYTES]
    return raw.decode("utf-8", "ignore").encode("utf-8")


def _error_message(fields):
    code, ref_type, k, raw = fields
    text = raw.rstrip(b"\0").decode("utf-8", "replace")
    return ERROR_CODES.get(code, f"code {code}"), TYPE_NAMES.get(ref_type, str(ref_type)), k, text


def max_start_time(h):
    """The largest |t_start| [s] a target takes for its sampling step ``h`` [s]: t_start + k h must resolve a
    millionth of a step (the double's spacing there at most 1e-6 h), so that t = t_start + k h names step k."""
    return h * 2.0 ** 52 * 1e-6


def start_time_problem(t_start, h):
    """None if ``t_start`` [s] is usable with the sampling step ``h`` [s] (``max_start_time``), else why not."""
    limit = max_start_time(h)
    if not (math.isfinite(t_start) and abs(t_start) <= limit):
        return (f"t_start = {t_start!r} s is out of range: allowed |t_start| <= {limit:.6g} s with h = {h!r} s "
                "(beyond it t_start + k h no longer tells the steps apart)")
    return None


def check_link_parameters(host, port, timeout_s, mode):
    """LinkError naming the first of the bridge's parameters that is out of range."""

    def bad(name, value, allowed):
        return LinkError(f"parameter {name} = {value!r} is out of range: allowed {allowed}", name)

    if not isinstance(host, str) or not host.strip():
        raise bad("host", host, "a host name or IP address")
    if not isinstance(port, int) or not 1 <= port <= 65535:
        raise bad("port", port, "an integer in [1, 65535]")
    if not (isinstance(timeout_s, (int, float)) and 0.0 < timeout_s <= MAX_TIMEOUT_S):
        raise bad("timeout_s", timeout_s, f"in (0, {MAX_TIMEOUT_S:g}] (seconds)")
    if mode not in (0, 1):
        raise bad("mode", mode, "0 (compensation only) or 1 (estimate/scale)")


def _what(what):
    if isinstance(what, tuple):
        name, k, t = what
        return f"{name} k = {k} (t = {t:.9g} s)"
    return what


class Link:
    """The host's end of the link to one target: ``start``, then ``step`` per macro step, ``stop``.

    Requests go out one at a time; each is retransmitted unchanged (same
    sequence number) after RETRY_FIRST_S, then at doubling intervals up to
    RETRY_MAX_S, until its reply arrives or ``timeout_s`` has passed since the
    first transmission.  Replies are validated; anything else is dropped and
    counted in ``counters``.
    """

    def __init__(self, host, port, timeout_s=DEFAULT_TIMEOUT_S, mode=1, spin_s=SPIN_S, delay_steps=0):
        check_link_parameters(host, port, timeout_s, mode)
        self.delay_steps = int(delay_steps)
        self.target = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
        self.timeout_s = float(timeout_s)
        self.mode = mode
        try:
            family, kind, proto, _, address = socket.getaddrinfo(host, port, 0, socket.SOCK_DGRAM)[0]
        except (socket.gaierror, UnicodeError) as exc:
            raise LinkError(f"cannot resolve target host {host!r}: {exc}") from None
        self.sock = socket.socket(family, kind, proto)
        try:
            self.sock.connect(address)  # the kernel then delivers only the target's datagrams
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"cannot reach target {self.target}: {exc}") from None
        self.sock.setblocking(False)
        self._poll = select.poll()
        self._poll.register(self.sock, select.POLLIN)
        self.spin_s = float(spin_s)
        self.session = int.from_bytes(os.urandom(4), "big") or 1
        self.seq = 0
        self.last_rx_seq = None
        self.counters = dict.fromkeys(("sent", "retransmits", "received", "accepted", "refused"), 0)
        self.counters.update(dict.fromkeys(DROP_REASONS, 0))
        self.steps = 0
        self.rtt_sum = 0.0
        self.rtt_max = 0.0
        self.h = None
        self.ready = None
        self.failed = None
        self._rx = bytearray(RECV_BUFFER)
        self._tx_step = bytearray(SIZES[STEP])
        self._step_struct = STRUCTS[STEP]
        self._clock = time.perf_counter

    # ------------------------------------------------------------------ requests
    def start(self, t_start, h=0.0):
        """START the session (mode, t_start, h: 0 if not known yet); returns READY's fields as a dict."""
        self.seq = seq = next_seq(self.seq)
        data = encode(START, self.session, seq, 0, self.mode, self.delay_steps, float(t_start), float(h))
        mode, p, h, T, T0, Phi = self._exchange(data, seq, READY, None, "START")
        if mode != self.mode:
            raise LinkError(f"target {self.target} answered START in mode {mode}, not {self.mode}")
        self.h = h
        self.ready = {"mode": mode, "p": p, "h": h, "T": T, "T0": T0, "Phi": Phi}
        return self.ready

    def reset(self):
        """RESET the target's controller to its state at START; returns READY's fields."""
        self.seq = seq = next_seq(self.seq)
        mode, p, h, T, T0, Phi = self._exchange(encode(RESET, self.session, seq, 0), seq, READY, None, "RESET")
        self.ready = {"mode": mode, "p": p, "h": h, "T": T, "T0": T0, "Phi": Phi}
        return self.ready

    def step(self, k, t, h, q1, q2, dq1, dq2):
        """The target's outputs (tau1, tau2, F_hat_x, F_hat_y, F_R_x, F_R_y, phase) of step k at time t."""
        if not 0 <= k < 1 << 64:
            raise LinkError(f"step index k = {k} (t = {t!r} s) is not in [0, 2**64): t is before the start time")
        self.seq = seq = next_seq(self.seq)
        self._step_struct.pack_into(self._tx_step, 0, MAGIC, VERSION, STEP, 0, SIZES[STEP], self.session, seq, 0,
                                    k, t, h, q1, q2, dq1, dq2)
        t0 = self._clock()
        out = self._exchange(self._tx_step, seq, OUTPUT, k, ("STEP", k, t))
        rtt = self._clock() - t0
        self.steps += 1
        self.rtt_sum += rtt
        if rtt > self.rtt_max:
            self.rtt_max = rtt
        return out[1:]

    def stop(self, wait_s=0.2):
        """STOP the session; waits up to ``wait_s`` for the ACK (False if none came).  Never raises."""
        self.seq = seq = next_seq(self.seq)
        data = encode(STOP, self.session, seq, 0)
        if self.failed is not None:  # the target is gone or refused: say goodbye once, do not wait
            self._send(data)
            return False
        try:
            self._exchange(data, seq, ACK, None, "STOP", timeout_s=min(wait_s, self.timeout_s))
        except LinkError:
            return False
        return True

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass

    def summary(self):
        """One line: steps, round trips, counters (only what is not zero)."""
        c = self.counters
        mean = self.rtt_sum / self.steps if self.steps else 0.0
        drops = {r: c[r] for r in DROP_REASONS if c[r]}
        text = (f"link to target {self.target}: {self.steps} steps, round trip mean {mean * 1e6:.0f} us, "
                f"max {self.rtt_max * 1e6:.0f} us; sent {c['sent']} (retransmits {c['retransmits']}), "
                f"received {c['received']}, accepted {c['accepted']}")
        text += "; dropped: " + (", ".join(f"{r} {n}" for r, n in drops.items()) if drops else "none")
        return text

    @property
    def dropped(self):
        return sum(self.counters[r] for r in DROP_REASONS)

    # ------------------------------------------------------------------ machinery
    def _send(self, data):
        try:
            self.sock.send(data)
        except OSError as exc:  # ECONNREFUSED from an earlier ICMP port unreachable, ENOBUFS, ...
            return exc
        self.counters["sent"] += 1
        return None

    def _exchange(self, data, seq, want, k, what, timeout_s=None):
        """Send ``data`` and return the body fields of its valid reply of type ``want`` (step ``k``).

        ``what`` names the request in messages: a name, or ("STEP", k, t) (formatted only if needed).
        """
        _comanip_interruptible_wait = True  # noqa: F841 - a Ctrl-C may end this wait (orchestrator/session/stops.py)
        clock = self._clock
        counters = self.counters
        recv_into = self.sock.recv_into
        poll = self._poll.poll
        sched_yield = os.sched_yield
        rx = self._rx
        timeout = self.timeout_s if timeout_s is None else timeout_s
        first = clock()
        deadline = first + timeout
        spin_until = first + self.spin_s
        retry = RETRY_FIRST_S
        next_send = first + retry
        sends = 1
        issue = self._send(data)
        dropped_before = self.dropped
        while True:
            try:
                n = recv_into(rx)
            except OSError as exc:  # nothing there yet (BlockingIOError), or an error report
                waiting = isinstance(exc, BlockingIOError)
                if not waiting:
                    if isinstance(exc, ConnectionRefusedError):  # ICMP port unreachable: nothing listens there
                        counters["refused"] += 1
                    issue = exc
                now = clock()
                if now >= deadline:
                    self.failed = self._timeout_message(what, timeout, now - first, sends, issue, dropped_before)
                    raise LinkError(self.failed) from None
                if now >= next_send:
                    issue = self._send(data) or issue
                    counters["retransmits"] += 1
                    sends += 1
                    retry = min(2.0 * retry, RETRY_MAX_S)
                    next_send = now + retry
                if now >= spin_until or not waiting:  # sleep until a datagram, a retransmission or the deadline
                    poll((min(next_send, deadline) - now) * 1e3)
                else:  # spinning: let whatever else wants this CPU (the target, perhaps) run first
                    sched_yield()
                continue
            counters["received"] += 1
            try:
                mtype, session, rseq, ack, fields = decode(rx, n, REPLIES)
            except Malformed as m:
                counters[m.reason] += 1
                continue
            if session != self.session:
                counters["wrong_session"] += 1
                continue
            if rseq == self.last_rx_seq:  # the reply already accepted, again
                counters["duplicate"] += 1
                continue
            if ack != seq:  # answers an earlier request
                counters["stale"] += 1
                continue
            if mtype == ERROR:
                self.last_rx_seq = rseq
                counters["accepted"] += 1
                code, ref, rk, text = _error_message(fields)
                self.failed = f"target {self.target} refused {_what(what)}: {code}: {text}"
                raise LinkError(self.failed)
            if mtype != want:
                counters["unexpected"] += 1
                continue
            if k is not None and fields[0] != k:
                counters["stale"] += 1
                continue
            self.last_rx_seq = rseq
            counters["accepted"] += 1
            return fields

    def _timeout_message(self, what, timeout, waited, sends, issue, dropped_before):
        text = (f"no reply from target {self.target} to {_what(what)} within timeout_s = {timeout:g} s "
                f"(waited {waited:.3f} s, sent {sends} times")
        if isinstance(issue, ConnectionRefusedError):
            text += "; port unreachable: is the target running?"
        elif issue is not None:
            text += f"; {issue}"
        dropped = self.dropped - dropped_before
        if dropped:
            text += f"; dropped {dropped} invalid datagrams"
        return text + ")"
