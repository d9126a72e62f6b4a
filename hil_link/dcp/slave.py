"""A DCP slave on UDP_IPv4: the state machine of ``statemachine.py`` on sockets (``docs/dcp-profile.md`` §5).

``Slave(description, step)`` binds the description's Control host and port (or the ones given;
port 0 picks a free port and writes it back into ``description.control_port``), answers the master
from that socket, sends its data from it too (as DCPLib does), and opens one more socket for every
other address a CFG_source_network_information / CFG_param_network_information names.  ``serve``
runs the loop in the calling thread until a condition, a duration or ``stop``; ``start`` runs it
in a daemon thread.  Soft-real-time steps are timed on the monotonic clock (poll(2) until shortly
before the step, then spinning for ``spin_s``), late steps counted in ``counters["late_steps"]``.

Standard library only.
"""

import os
import select
import socket
import threading
import time

from .constants import Error, State
from .statemachine import SlaveCore

__all__ = ["Slave"]

RECV_BUFFER = 2048  # > MAX_PDU (1020), so an oversized datagram is seen as such
POLL_MAX_S = 0.05  # the loop looks at its stop flag at least this often [s]


class Slave:
    """A generic DCP slave: the user supplies the step function over named, typed inputs and outputs.

    Parameters
    ----------
    description : dcpx.SlaveDescription
        The slave's description (the dcpx the master reads).
    step : callable
        ``step(k, t, dt, inputs) -> outputs``: k base steps done so far, t = k * resolution [s],
        dt = steps * resolution [s], inputs and outputs as dicts by variable name.
    host, port : str, int, optional
        Control address to bind; default the description's Control host and port.  Port 0: a free
        one, written back into ``description.control_port``.
    initialize, configure, takeover, master_timeout_s, master_only : optional
        See ``SlaveCore``; ``serve`` ends a vanished master's session (``SlaveCore.check_master``) within
        ``master_timeout_s`` plus one pass of its loop (``POLL_MAX_S``).
    spin_s : float
        How long before a soft-real-time step, and after a datagram, the loop polls without sleeping [s].
    """

    def __init__(self, description, step, *, host=None, port=None, initialize=None, configure=None, spin_s=0.0005,
                 takeover=False, master_timeout_s=None, master_only=False):
        host = host or description.control_host or "127.0.0.1"
        port = description.control_port if port is None else port
        if port is None:
            raise ValueError(f"slave description {description.name!r} has no Control port and none was given")
        self.core = SlaveCore(description, step, initialize=initialize, configure=configure, takeover=takeover,
                              master_timeout_s=master_timeout_s, master_only=master_only)
        self.description = description
        self.spin_s = float(spin_s)
        self.sock = self._bind(host, port)
        self.host, self.port = self.sock.getsockname()[:2]
        if port == 0:
            description.control_port = self.port
        self._data_socks = {}
        self._generation = self.core.listen_generation
        self._poll = select.poll()
        self._poll.register(self.sock, select.POLLIN)
        self._fds = {self.sock.fileno(): self.sock}
        self._rx = bytearray(RECV_BUFFER)
        self._stop = threading.Event()
        self._thread = None
        self.send_errors = 0

    @staticmethod
    def _bind(host, port):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise OSError(exc.errno, f"cannot bind a DCP slave socket to {host}:{port}: {exc.strerror}") from None
        sock.setblocking(False)
        return sock

    # ------------------------------------------------------------------ public
    @property
    def state(self):
        return self.core.state

    @property
    def counters(self):
        return self.core.counters

    def serve(self, duration_s=None, until=None):
        """Run the slave until ``until(self.core)`` is true, ``duration_s`` passed, or ``stop()``.

        Returns the slave's final state.
        """
        core = self.core
        mono = time.monotonic
        deadline = None if duration_s is None else mono() + duration_s
        spin_s = self.spin_s
        busy_until = 0.0  # after a datagram the loop spins for spin_s: a lockstep master sends the next soon
        while not self._stop.is_set():
            now = mono()
            if deadline is not None and now >= deadline:
                break
            wait = POLL_MAX_S
            if deadline is not None:
                wait = min(wait, deadline - now)
            if core.next_tick is not None:
                wait = min(wait, core.next_tick - now)
            if wait > spin_s and now >= busy_until:
                events = self._poll.poll(max(0.0, wait - spin_s) * 1e3)
            else:
                events = self._poll.poll(0)
                if not events:
                    os.sched_yield()
            if events:
                for fd, _ in events:
                    self._drain(self._fds[fd])
                busy_until = mono() + spin_s
            if core.next_tick is not None and mono() >= core.next_tick:
                self._transmit(core.tick(mono()))
            if core.master_heard is not None and core.master_timeout_s is not None:
                core.check_master(mono())
            if self._generation != core.listen_generation:
                self._reconcile()
            if until is not None and until(core):
                break
        return core.state

    def start(self, until=None):
        """Run ``serve(until=until)`` in a daemon thread; returns self."""
        self._stop.clear()
        self._thread = threading.Thread(target=self.serve, kwargs={"until": until}, name="dcp-slave", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s=2.0):
        """Ask the loop to end and wait for the thread (if ``start`` was used)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None

    def close(self):
        self.stop()
        for s in list(self._data_socks.values()) + [self.sock]:
            try:
                s.close()
            except OSError:
                pass
        self._data_socks.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def summary(self):
        """One line: state, steps, what was sent, received, dropped and refused."""
        c = self.core.counters
        drops = {k: v for k, v in c.items() if k not in ("received", "sent", "acks", "nacks", "notifications",
                                                          "steps", "data_in", "data_out", "data_gaps", "late_steps",
                                                          "takeovers", "reregisters", "takeovers_refused",
                                                          "masters_vanished")
                 and v}
        text = (f"DCP slave {self.description.name!r} on {self.host}:{self.port}: state {self.core.state.name}, "
                f"{c['steps']} steps ({c['late_steps']} late, max {self.core.max_late_s * 1e3:.2f} ms); "
                f"received {c['received']}, sent {c['sent']} (acks {c['acks']}, nacks {c['nacks']}, "
                f"notifications {c['notifications']}, data {c['data_out']}); data in {c['data_in']}")
        text += "; dropped: " + (", ".join(f"{k} {v}" for k, v in drops.items()) if drops else "none")
        if self.core.nacks_by_error:
            text += "; nacks: " + ", ".join(f"{k} {v}" for k, v in self.core.nacks_by_error.items())
        return text

    # ------------------------------------------------------------------ machinery
    def _drain(self, sock):
        core = self.core
        rx = self._rx
        while True:
            try:
                n, addr = sock.recvfrom_into(rx)
            except BlockingIOError:
                return
            except OSError:  # e.g. an ICMP error report on some platforms: nothing to read
                return
            self._transmit(core.handle(memoryview(rx)[:n], addr, time.monotonic()))

    def _transmit(self, datagrams):
        sendto = self.sock.sendto
        for data, addr in datagrams:
            try:
                sendto(data, addr)
            except OSError:
                self.send_errors += 1

    def _reconcile(self):
        """Open a socket for every data address the configuration names (other than the control one)."""
        core = self.core
        self._generation = core.listen_generation
        wanted = set()
        for ip, port in core.listen:
            if port == self.port and (ip in (self.host, "0.0.0.0") or self.host == "0.0.0.0"):
                continue  # the control socket receives it
            wanted.add((ip, port))
        for addr in list(self._data_socks):
            if addr not in wanted:
                s = self._data_socks.pop(addr)
                self._poll.unregister(s)
                del self._fds[s.fileno()]
                s.close()
        for addr in wanted - set(self._data_socks):
            try:
                s = self._bind(*addr)
            except OSError as exc:
                if core.state not in (State.ERROR_HANDLING, State.ERROR_RESOLVED):
                    self._transmit(core.fail(Error.INVALID_NETWORK_INFORMATION, str(exc)))
                continue
            self._data_socks[addr] = s
            self._poll.register(s, select.POLLIN)
            self._fds[s.fileno()] = s
