"""The ``comanip`` command as a process (the console script and ``python -m comanip``): Ctrl-C and SIGTERM
are handled from its first line to its last.

The signal rule (README, "Exit statuses"): Ctrl-C (SIGINT) exits 130, SIGTERM 143, with one line on stderr
and no traceback, whenever the signal comes:

* while the command's modules load (before ``orchestrator.cli.main`` runs):
  ``comanip: interrupted by SIGTERM (nothing written)``;
* while the command runs: the command's own handling (``orchestrator.cli.main``, ``orchestrator.cli.stops``);
* after the command has finished: nothing changes, the exit status is the command's (both signals are
  ignored from then on).

A signal that lands while Python runs a finalizer or a weakref callback (the garbage collector's, at any
allocation) cannot raise there; Python would print "Exception ignored in ..." with a traceback and go on.
Such a stop is taken off that path: while the modules load it ends the command as above once they have
loaded; later the command's own handling has it (``orchestrator.cli.stops``).

Only the interpreter's own start-up, before this module runs, is outside it: there SIGTERM ends the process
by its default action (nothing written yet) and SIGINT gives Python's own KeyboardInterrupt message.  This
module imports nothing but the standard library's ``signal`` and ``sys`` before it installs its handlers.
"""

import signal
import sys

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _Stop(KeyboardInterrupt):
    def __init__(self, signum):
        super().__init__("interrupted")
        self.signum = signum


def _stop(signum, frame):
    raise _Stop(signum)


def _unraisable_hook(previous, swallowed):
    """A sys.unraisablehook that notes a _Stop (raised in a finalizer or a weakref callback) in ``swallowed``
    instead of printing it, and hands anything else to ``previous``."""
    def hook(info):
        if isinstance(info.exc_value, _Stop):
            swallowed.append(info.exc_value.signum)
        else:
            previous(info)

    return hook


def main():
    """Run ``comanip`` with ``sys.argv``; returns its exit status."""
    for signum in SIGNALS:
        signal.signal(signum, _stop)
    swallowed = []
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _unraisable_hook(previous_hook, swallowed)
    status = None
    try:
        try:
            from comanip.orchestrator.cli import main as command

            if swallowed:  # a signal while the modules loaded, inside a finalizer
                raise _Stop(swallowed[0])
            status = command(sys.argv[1:])
        finally:
            for signum in SIGNALS:  # done (or stopped): a later signal changes nothing
                signal.signal(signum, signal.SIG_IGN)
            sys.unraisablehook = previous_hook
    except KeyboardInterrupt as stop:  # came before the command handles signals, or after it returned
        if status is None:
            signum = getattr(stop, "signum", signal.SIGINT)
            print(f"comanip: interrupted by {signal.Signals(signum).name} (nothing written)", file=sys.stderr)
            status = 128 + signum
    return status
