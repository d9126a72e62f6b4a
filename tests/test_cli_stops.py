"""StopRequests (orchestrator/session/stops.py): a signal that lands in a finalizer or a weakref callback."""

import gc
import importlib
import os
import signal
import sys
import weakref

import pytest
from comanip.orchestrator.errors import Interrupted
from comanip.orchestrator.session.stops import StopRequests


class _Thing:
    pass


def _signal_inside_a_weakref_callback():
    """Deliver SIGINT while a weakref callback runs (the handler runs at the callback's next bytecode)."""
    def callback(_ref):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10 ** 5):
            pass

    thing = _Thing()
    ref = weakref.ref(thing, callback)
    del thing  # the callback runs here; an exception raised in it cannot propagate
    gc.collect()
    return ref


@pytest.fixture
def unraisable():
    """What reaches sys.unraisablehook (Python prints it: "Exception ignored in ...") while the test runs."""
    seen = []
    previous, sys.unraisablehook = sys.unraisablehook, lambda info: seen.append(type(info.exc_value))
    yield seen
    sys.unraisablehook = previous


def test_a_signal_in_a_weakref_callback_is_not_printed_and_check_raises_it(unraisable):
    with pytest.raises(Interrupted), StopRequests() as stops:
        _signal_inside_a_weakref_callback()
        assert stops.received == signal.SIGINT
        stops.check()
    assert unraisable == []


def test_a_signal_in_a_weakref_callback_after_the_last_check_changes_nothing(unraisable):
    """The command's work is done (no check follows): leaving the block raises nothing, prints nothing."""
    with StopRequests() as stops:
        _signal_inside_a_weakref_callback()
    assert stops.received == signal.SIGINT and unraisable == []


def test_other_unraisable_exceptions_still_reach_the_previous_hook(unraisable):
    class Bad:
        def __del__(self):
            raise ValueError("in a finalizer")

    with StopRequests():
        Bad()
        gc.collect()
    assert unraisable == [ValueError]



SIGNALLED_MODULE = """
import os, signal
try:
    os.kill(os.getpid(), signal.SIGINT)
    for _ in range(10 ** 5):
        pass
except KeyboardInterrupt as exc:  # as an extension module that imports as it initialises does (numpy)
    raise ImportError("PyCapsule_Import could not import module 'datetime'") from exc
DONE = True
"""


def test_a_signal_inside_an_import_is_noted_and_check_raises_it(tmp_path, monkeypatch):
    """Raised there, the signal would become an ImportError with a traceback (numpy's C import does that)."""
    (tmp_path / "signalled_during_import.py").write_text(SIGNALLED_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(Interrupted), StopRequests() as stops:
        module = importlib.import_module("signalled_during_import")  # written above, not a dependency
        assert module.DONE and stops.received == signal.SIGINT
        stops.check()
