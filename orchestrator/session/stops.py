"""Ctrl-C (SIGINT) and SIGTERM during a command: stop where it is safe, never in the middle of a write or an FMU call.

``StopRequests`` handles both signals alike for as long as it is entered: a
signal raises ``Interrupted`` at once, except inside ``shielded()`` (loading or
freeing FMUs, whose Python code runs in this interpreter, and writing a file),
where it is only noted; ``check()`` raises it at the next safe point.  While the co-simulation
steps, the master installs its own handler (it stops between steps and returns
what was simulated); ``received`` tells afterwards which signal came.

Two more places where a signal is only noted, for the next ``check()`` to raise: inside an import
(an extension module that imports as it initialises turns the exception into an ImportError with a
traceback: numpy's "PyCapsule_Import could not import module 'datetime'"), and a finalizer or a
weakref callback (the garbage collector's, at any allocation), where an exception cannot propagate:
Python would print "Exception ignored in ..." and go on; while entered, ``StopRequests`` takes such
an ``Interrupted`` off that path silently.  After the command's last ``check()`` its work is done, and such a signal
changes nothing, as one after the command has returned (``comanip.command``).
"""

import contextlib
import signal
import sys

from comanip.command import in_import

from ..errors import Interrupted

__all__ = ["StopRequests"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)
WAIT_MARK = "_comanip_interruptible_wait"  # a local variable by this name marks a wait a signal may end


def _in_interruptible_wait(frame):
    """True if the signal came during a wait that is ready for it (e.g. the HIL bridge waiting for its
    target: it turns the KeyboardInterrupt into an fmi2Error and its message), even inside an FMU call."""
    while frame is not None:
        if frame.f_locals.get(WAIT_MARK):
            return True
        frame = frame.f_back
    return False


class StopRequests:
    def __init__(self):
        self.received = None  # the first signal's number
        self._depth = 0
        self._previous = {}
        self._unraisable = None  # sys.unraisablehook before __enter__

    def _handler(self, signum, frame):
        if self.received is None:
            self.received = signum
        if (self._depth == 0 and not in_import(frame)) or _in_interruptible_wait(frame):
            raise Interrupted(self.received)

    def _unraisable_hook(self, info):
        if not isinstance(info.exc_value, Interrupted):  # an Interrupted: noted in ``received`` already
            self._unraisable(info)

    def __enter__(self):
        try:
            for signum in SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handler)
        except ValueError:  # not the main thread: signals stay as they are
            return self
        self._unraisable, sys.unraisablehook = sys.unraisablehook, self._unraisable_hook
        return self

    def __exit__(self, *exc):
        for signum, handler in self._previous.items():
            if handler is not None:
                signal.signal(signum, handler)
        if self._unraisable is not None:
            sys.unraisablehook, self._unraisable = self._unraisable, None
        return False

    def note(self, signum):
        """Record a signal that someone else (the master) handled."""
        if self.received is None:
            self.received = signum

    def check(self):
        """Raise Interrupted if a signal came."""
        if self.received is not None:
            raise Interrupted(self.received)

    @contextlib.contextmanager
    def shielded(self):
        """A section a signal must not cut short (an FMU call, a write): the signal is only noted.

        The caller decides where to act on it (``check``).
        """
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1

    @staticmethod
    def name(signum):
        return signal.Signals(signum).name
