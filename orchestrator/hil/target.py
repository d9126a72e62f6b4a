"""The HIL target: the controller behind a UDP socket, the stand-in for a real-time board.

``TargetServer`` is the target's side of the protocol (hil_link/comanip_v1.py,
docs/hil-protocol.md): one session at a time, each request validated and
answered at most once, repeated requests answered from the cached reply, so
steps are idempotent.  It runs the controller's numerical core with the same
parameters as the controller FMU, so its outputs are bit for bit the FMU's.
``serve`` is the blocking loop of ``comanip target`` (``run_target``), with the
hidden fault injector ``chaos.Chaos`` (``--chaos SEED``) if asked for.
"""

import json
import os
import select
import signal
import socket
import sys
import time

from comanip.controller import EstimateScaleController
from comanip.controller.parameters import CONTROLLER_PARAMETERS, controller_params
from comanip.hil_link import comanip_v1 as hp
from comanip.plant.time_grid import steps_in
from comanip.plant.validation import ParameterError

from .chaos import Chaos

__all__ = ["TargetServer", "serve", "run_target", "open_socket", "parameter_summary", "values_from_ssv"]

TARGET_COUNTERS = ("received", "requests", "steps", "duplicates_answered", "errors_sent", "send_errors")


class _Session:
    __slots__ = ("session", "peer", "start_seq", "ready", "params", "t_start", "core", "last_seq", "last_reply",
                 "last_k", "last_body", "last_result", "steps", "stopped")

    def __init__(self, session, peer, start_seq, params, t_start):
        self.session, self.peer, self.start_seq = session, peer, start_seq
        self.params, self.t_start = params, t_start
        self.core = EstimateScaleController(params, t_start=t_start)
        self.ready = None
        self.last_seq = start_seq
        self.last_reply = None
        self.last_k = -1
        self.last_body = None
        self.last_result = None  # (type, fields) of the reply to step last_k
        self.steps = 0
        self.stopped = False


def _peer_text(peer):
    host, port = peer[0], peer[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


class TargetServer:
    """The target's protocol state machine: ``handle(datagram) -> reply datagram or None``.

    values: Controller parameter values over the defaults (the paper scenario);
    the mode comes with each START.  ``log(text)``: where session events go.
    """

    def __init__(self, values=None, log=None):
        self.values = dict(values or {})
        self.params = controller_params(self.values)  # ParameterError now rather than at the first START
        self.log = log or (lambda text: None)
        self.seq = 0
        self.session = None
        self.fresh = False  # the last reply was computed now (not a cached or error reply)
        self.counters = dict.fromkeys(TARGET_COUNTERS, 0)
        self.counters.update(dict.fromkeys(hp.DROP_REASONS, 0))
        self.counters.pop("duplicate")  # a target answers duplicates (duplicates_answered), it drops none

    def _next(self):
        self.seq = hp.next_seq(self.seq)
        return self.seq

    def reply(self, mtype, session, ack, *fields):
        return hp.encode(mtype, session, self._next(), ack, *fields)

    def _error(self, session, ack, code, ref_type, k, text):
        self.counters["errors_sent"] += 1
        name = hp.ERROR_CODES[code]
        return self.reply(hp.ERROR, session, ack, code, ref_type, k, hp.error_text(text or name))

    def handle(self, buf, n, peer):
        c = self.counters
        c["received"] += 1
        self.fresh = False
        try:
            mtype, session, seq, ack, f = hp.decode(buf, n, hp.REQUESTS)
        except hp.Malformed as m:
            c[m.reason] += 1
            return None
        s = self.session
        if mtype == hp.START:
            if s is not None and s.session == session and s.peer == peer and s.start_seq == seq:
                c["duplicates_answered"] += 1
                return s.ready
            c["requests"] += 1
            return self._start(session, seq, peer, f)
        if s is None or s.session != session:
            c["wrong_session"] += 1
            return self._error(session, seq, 1, mtype, f[0] if mtype == hp.STEP else 0,
                               "no such session on this target (restarted, or another host started one)")
        if peer != s.peer:
            c["wrong_peer"] += 1
            return None
        if seq == s.last_seq:  # the same request again (its reply was lost or is late)
            c["duplicates_answered"] += 1
            return s.last_reply
        if s.stopped:
            c["wrong_session"] += 1
            return self._error(session, seq, 1, mtype, 0, "session stopped")
        if mtype == hp.STEP:
            reply = self._step(s, seq, buf, f)
            if reply is None:
                return None
        elif mtype == hp.RESET:
            c["requests"] += 1
            s.core = EstimateScaleController(s.params, t_start=s.t_start)
            s.last_k, s.last_body, s.last_result = -1, None, None
            reply = self._ready(s, seq)
            self.log(f"session 0x{s.session:08x}: RESET after {s.steps} steps")
            s.steps = 0
        else:  # STOP
            c["requests"] += 1
            s.stopped = True
            reply = self.reply(hp.ACK, session, seq)
            self.log(f"session 0x{s.session:08x}: STOP after {s.steps} steps")
        s.last_seq, s.last_reply = seq, reply
        return reply

    def _ready(self, s, seq):
        P = s.params
        return self.reply(hp.READY, s.session, seq, P.mode, P.p, P.h, P.T, P.T0, P.Phi)

    def _start(self, session, seq, peer, f):
        mode, delay_steps, t_start, h = f
        try:
            params = controller_params(dict(self.values, mode=mode, delay_steps=delay_steps))
        except ParameterError as exc:
            return self._error(session, seq, 2, hp.START, 0, str(exc))
        if h != 0.0 and steps_in(h, params.h) != 1:  # one step of h, by the time grid's tolerance
            return self._error(session, seq, 3, hp.START, 0,
                               f"step h = {h!r} s differs from the target's sampling step h = {params.h!r} s")
        problem = hp.start_time_problem(t_start, params.h)
        if problem:  # e.g. 1e308: t_start + h == t_start, and STEP 1 would be refused as BAD_TIME
            return self._error(session, seq, 2, hp.START, 0, f"START: {problem}")
        old = self.session
        s = self.session = _Session(session, peer, seq, params, t_start)
        s.ready = s.last_reply = self._ready(s, seq)
        note = ""
        if old is not None and not old.stopped:
            note = f" (replaces session 0x{old.session:08x} after {old.steps} steps)"
        self.log(f"session 0x{session:08x} from {_peer_text(peer)}: START mode {params.mode}, "
                 f"delay_steps {params.delay_steps}, t_start {t_start!r} s{note}")
        return s.ready

    def _step(self, s, seq, buf, f):
        c = self.counters
        k, t, h, q1, q2, dq1, dq2 = f
        body = bytes(buf[hp.HEADER.size:hp.SIZES[hp.STEP]])
        if k == s.last_k:  # a renumbered repeat of the last step: the same reply, never recomputed
            if body != s.last_body:
                c["requests"] += 1
                return self._error(s.session, seq, 7, hp.STEP, k,
                                   f"step k = {k} repeated with inputs other than the ones computed")
            c["duplicates_answered"] += 1
            mtype, fields = s.last_result
            return self.reply(mtype, s.session, seq, *fields)
        if k < s.last_k:
            c["stale"] += 1
            return None
        c["requests"] += 1
        P = s.params
        if k != s.last_k + 1:
            return self._error(s.session, seq, 4, hp.STEP, k, f"step k = {k}: expected k = {s.last_k + 1}")
        if steps_in(h, P.h) != 1:  # one step of h, by the time grid's tolerance (plant/time_grid.py)
            return self._error(s.session, seq, 3, hp.STEP, k,
                               f"communication step {h!r} s differs from the target's sampling step h = {P.h!r} s")
        if int(round((t - s.t_start) / P.h)) != k:
            return self._error(s.session, seq, 5, hp.STEP, k,
                               f"t = {t!r} s is not t_start + k h = {s.t_start + k * P.h!r} s")
        s.last_k, s.last_body = k, body
        try:
            out = s.core.step(t, q1, q2, dq1, dq2)
        except ArithmeticError as exc:  # SingularJacobianError, ControllerFault, ZeroDivisionError
            text = f"step at t = {t!r} s failed: {exc}"
            s.last_result = (hp.ERROR, (6, hp.STEP, k, hp.error_text(text)))
            return self._error(s.session, seq, 6, hp.STEP, k, text)
        s.last_result = (hp.OUTPUT, (k, *out))
        s.steps += 1
        c["steps"] += 1
        self.fresh = True
        return self.reply(hp.OUTPUT, s.session, seq, k, *out)


def open_socket(host, port):
    """A UDP socket bound to (host, port); OSError if that is impossible."""
    family, kind, proto, _, address = socket.getaddrinfo(host, port, 0, socket.SOCK_DGRAM, 0, socket.AI_PASSIVE)[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.bind(address)
    except OSError:
        sock.close()
        raise
    return sock


def parameter_summary(params):
    a = params.arm
    return (f"arm l = ({a.l1!r}, {a.l2!r}) m, m = ({a.m1!r}, {a.m2!r}) kg, J = ({a.J1!r}, {a.J2!r}) kg.m2; "
            f"p = {params.p}, K = {tuple(params.gains)!r}; T = {params.T!r} s, T0 = {params.T0!r} s, "
            f"Phi = {params.Phi!r} (Psi = {params.Psi:g}); M = [{params.M_min!r}, {params.M_max!r}] kg; "
            f"h = {params.h!r} s")


class _Stop(BaseException):
    """SIGINT/SIGTERM: ends the serving loop.  Not an Exception: code that catches a failing step's
    exceptions (the DCP slave's step callback) must not swallow it."""


def _raise_stop(signum, frame):
    for sig in (signal.SIGINT, signal.SIGTERM):  # one stop: a second signal must not interrupt the cleanup
        signal.signal(sig, signal.SIG_IGN)
    raise _Stop(signal.Signals(signum).name)


# The main thread sleeps in poll(2) at most this long: a signal delivered to another thread
# (a library's worker) then still reaches the Python handler soon.
_POLL_MS = 100


def serve(sock, server, chaos=None, spin_s=hp.SPIN_S, should_stop=None):
    """Answer datagrams on ``sock`` until SIGINT/SIGTERM (installed by the caller to raise) or ``should_stop()``.

    After each reply the loop polls without sleeping for ``spin_s`` seconds (a
    lockstep host sends its next request soon), then sleeps in poll(2).
    """
    rx = bytearray(hp.RECV_BUFFER)
    sock.setblocking(False)
    poller = select.poll()
    poller.register(sock, select.POLLIN)
    recvfrom_into, sendto, clock = sock.recvfrom_into, sock.sendto, time.perf_counter
    handle = server.handle
    counters = server.counters
    spin_until = 0.0
    while should_stop is None or not should_stop():
        try:
            n, peer = recvfrom_into(rx)
        except BlockingIOError:
            if clock() >= spin_until:
                poller.poll(_POLL_MS)
            else:  # spinning: let whatever else wants this CPU (the host, perhaps) run first
                os.sched_yield()
            continue
        except OSError:
            continue  # e.g. a stray ICMP error report; a UDP server carries on
        reply = handle(rx, n, peer)
        if reply is None:
            continue
        datagrams = chaos.shape(reply, server) if chaos is not None and server.fresh else (reply,)
        for d in datagrams:
            try:
                sendto(d, peer)
            except OSError:
                counters["send_errors"] += 1
        spin_until = clock() + spin_s


def run_target(host, port, values, source_note, chaos_seed=None, spin_s=hp.SPIN_S, out=sys.stdout):
    """``comanip target``: print what is served, serve until SIGINT/SIGTERM, print the counters; 0."""

    def say(text):
        out.write(text + "\n")
        out.flush()

    server = TargetServer(values, log=say)
    sock = open_socket(host, port)
    bound = sock.getsockname()
    chaos = Chaos(chaos_seed) if chaos_seed is not None else None
    previous = {sig: signal.signal(sig, _raise_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    reason = None
    try:
        try:
            say(f"comanip target: controller on udp {_peer_text(bound)} "
                f"(comanip HIL protocol v{hp.VERSION}, docs/hil-protocol.md)")
            say(f"parameters: {source_note}: {parameter_summary(server.params)}")
            say("mode: set by each START (0 compensation only, 1 estimate/scale)")
            if not (bound[0].startswith("127.") or bound[0] == "::1"):
                say("warning: not a loopback address; the protocol has no authentication")
            if chaos is not None:
                say(f"chaos: seed {chaos_seed}, rate {chaos.rate}: replies are dropped, duplicated and corrupted")
            say("ready")
            serve(sock, server, chaos, spin_s)
        except _Stop as stop:
            reason = str(stop)
        sock.close()
        say("counters: " + json.dumps(server.counters))
        if chaos is not None:
            say("chaos injected: " + json.dumps(chaos.injected))
        say(f"stopped ({reason})")
    finally:
        if reason is None:  # not stopped by a signal; after one, further SIGINT/SIGTERM stay ignored
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return 0


def values_from_ssv(path):
    """({name: value} of the Controller.* entries of an SSV file, number of other entries ignored)."""
    from ..system.ssv import read_ssv

    values, ignored = {}, 0
    for key, value in read_ssv(path).items():
        comp, _, name = key.partition(".")
        if comp == "Controller" and name:
            values[name] = value
        else:
            ignored += 1
    unknown = [n for n in values if n not in CONTROLLER_PARAMETERS]
    if unknown:
        allowed = "one of " + ", ".join(CONTROLLER_PARAMETERS)
        raise ParameterError(f"Controller.{unknown[0]}", values[unknown[0]], allowed)
    return values, ignored
