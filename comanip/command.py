"""The ``comanip`` command as a process (the console script and ``python -m comanip``): Ctrl-C and SIGTERM
are handled from its first line to its last.

The signal rule (docs/commands.md, "Exit statuses"): Ctrl-C (SIGINT) exits 130, SIGTERM 143, with one line on stderr
and no traceback, whenever the signal comes:

* while the command's modules load (before ``orchestrator.cli.main`` runs):
  ``comanip: interrupted by SIGTERM (nothing written)``;
* while the command runs: the command's own handling (``orchestrator.cli.main``, ``orchestrator.session.stops``);
* after the command has finished: nothing changes, the exit status is the command's (both signals are
  ignored from then on).

Two places where a signal must not raise: inside an import (an extension module that imports as it
initialises turns the KeyboardInterrupt into an ImportError: numpy's "PyCapsule_Import could not import
module 'datetime'" with a traceback), and in a finalizer or a weakref callback (the garbage collector's, at
any allocation), where Python can only print it ("Exception ignored in ...").  There a stop is only
noted: while the modules load, it ends the command as above once they have loaded; later the command's
own handling has it (``orchestrator.session.stops``).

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


def in_import(frame):
    """True if ``frame`` (a signal handler's) is inside an import: a frame of importlib's own up its stack."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib._bootstrap"):
            return True
        frame = frame.f_back
    return False


REDELIVER_S = 0.05  # a signal noted inside an import is raised again this much later [s]


def _stopper(received):
    """The handler: notes the signal in ``received``; raises _Stop unless inside an import (module doc).

    Noted inside an import while the command runs (a command's own imports: Dask, pandas), the signal is
    raised again ``REDELIVER_S`` later (SIGALRM), as often as it takes the import to end, so that it stops
    the command instead of being lost (issue 31, item 7: a sweep stopped 1 s after its start ran to its end).
    """
    def stop(signum, frame):
        received.append(signum)
        if not in_import(frame):
            raise _Stop(signum)
        if hasattr(signal, "setitimer"):  # (not on Windows: there the import's end is the next check)
            signal.setitimer(signal.ITIMER_REAL, REDELIVER_S)

    return stop


def _redeliver(received):
    """The SIGALRM handler of ``_stopper``: the first noted signal raised again, to whoever handles it now."""
    def again(signum, frame):
        if received:
            signal.raise_signal(received[0])

    return again


def _unraisable_hook(previous):
    """A sys.unraisablehook that drops a _Stop (raised in a finalizer or a weakref callback: the handler noted it)
    and hands anything else to ``previous``."""
    def hook(info):
        if not isinstance(info.exc_value, _Stop):
            previous(info)

    return hook


def exit_status(exc):
    """The exit status a command ends with for the exception ``exc`` (docs/commands.md, "Exit statuses"), in one place:

    * 128 + the signal's number for Ctrl-C or SIGTERM (130, 143: a ``KeyboardInterrupt``, ``Interrupted``);
    * 2 for the user's error: a ``UserError`` (a refused option, file or output target: ``files.WriteRefused``,
      a folder in use: ``files.Busy``), a refused parameter (``ParameterError``), any other ``comanip.Error``
      that is a ``ValueError`` (a malformed system, parameter set, table), and every OS error (ENOSPC, EROFS,
      ENAMETOOLONG, ELOOP, EISDIR, ...) or a path too deep for Python (RecursionError);
    * 1 for any other ``comanip.Error`` (a co-simulation that failed, a sweep that cannot go on, a build);
    * None for anything else: a bug in comanip, whose traceback must show.
    """
    if isinstance(exc, KeyboardInterrupt):
        return 128 + getattr(exc, "signum", signal.SIGINT)
    from comanip.orchestrator.errors import UserError
    from comanip.plant.errors import Error

    if isinstance(exc, (UserError, OSError, RecursionError)) or isinstance(exc, Error) and isinstance(exc, ValueError):
        return 2
    if isinstance(exc, Error):
        return 1
    return None


def error_text(exc):
    """The one line (without the 'comanip CMD: error: ' prefix) of an exception ``exit_status`` maps."""
    if isinstance(exc, RecursionError):
        return "a path nested too deeply (more folders or links than comanip follows)"
    if isinstance(exc, OSError) and not str(exc).startswith(str(exc.filename or "\0")):
        where = f"{exc.filename}: " if exc.filename is not None else ""
        return f"{where}{exc.strerror or exc}"
    return " ".join(str(exc).split()) or type(exc).__name__


def main():
    """Run ``comanip`` with ``sys.argv``; returns its exit status."""
    received = []
    for signum in SIGNALS:
        signal.signal(signum, _stopper(received))
    if hasattr(signal, "SIGALRM"):
        signal.signal(signal.SIGALRM, _redeliver(received))
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _unraisable_hook(previous_hook)
    status = None
    try:
        try:
            from comanip.orchestrator.cli import main as command

            if received:  # a signal while the modules loaded, noted only (inside an import, or a finalizer)
                raise _Stop(received[0])
            status = command(sys.argv[1:])
        finally:
            for signum in SIGNALS:  # done (or stopped): a later signal changes nothing
                signal.signal(signum, signal.SIG_IGN)
            if hasattr(signal, "setitimer"):
                signal.setitimer(signal.ITIMER_REAL, 0)
            sys.unraisablehook = previous_hook
    except KeyboardInterrupt as stop:  # came before the command handles signals, or after it returned
        if status is None:
            signum = getattr(stop, "signum", signal.SIGINT)
            print(f"comanip: interrupted by {signal.Signals(signum).name} (nothing written)", file=sys.stderr)
            status = 128 + signum
    return status
