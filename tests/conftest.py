"""Shared fixtures: the FMUs are built once per session (into the FMU cache folder, reused when up to date); the
in-process reference the HIL tests compare with, once per session.

The suite's two sizes (docs/testing.md): tests marked ``slow`` (stress runs: many processes, valgrind, hundreds of
FMU cycles, hypothesis at 1,000 examples, whole 10 s runs in other hosts) run in CI (``CI=true`` or
``COMANIP_REQUIRE_OPTIONAL=1``, which .ci/run sets) and with ``--slow``; a local run without them deselects them and
says how many it left out.  An explicit ``-m`` expression chooses for itself.
"""

import os

import pytest

SLOW_HINT = "run them with --slow (CI runs them: CI=true or COMANIP_REQUIRE_OPTIONAL=1); docs/testing.md"


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False,
                     help="also run the tests marked slow (stress runs, long property tests; CI runs them)")


def full_suite(config):
    """True when the tests marked ``slow`` run: in CI, with ``--slow``, or when ``-m`` selects by marker."""
    ci = os.environ.get("CI", "").lower() in ("1", "true", "yes")
    required = os.environ.get("COMANIP_REQUIRE_OPTIONAL") == "1"
    return ci or required or config.getoption("--slow") or bool(config.getoption("markexpr"))


def pytest_collection_modifyitems(config, items):
    if full_suite(config):
        return
    slow = [item for item in items if item.get_closest_marker("slow") is not None]
    config.stash[_DESELECTED] = len(slow)
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if item.get_closest_marker("slow") is None]


_DESELECTED = pytest.StashKey[int]()


def pytest_report_header(config):
    if not full_suite(config):
        return f"tests marked slow are left out: {SLOW_HINT}"
    return None


def pytest_terminal_summary(terminalreporter, config):
    if full_suite(config):
        return
    left_out = config.stash.get(_DESELECTED, None)  # (under pytest-xdist the workers deselect: no count here)
    if left_out == 0:
        return
    count = f"{left_out} " if left_out is not None else ""
    terminalreporter.write_line(f"{count}tests marked slow were left out: {SLOW_HINT}")


@pytest.fixture(scope="session")
def fmus():
    from comanip.orchestrator.fmu_build import fmu_paths

    return fmu_paths()


@pytest.fixture(scope="session")
def hil_reference(tmp_path_factory, fmus):
    """The in-process controller FMU: ``comanip run --stop-time 0.3 --no-plots`` (both modes), its output folder."""
    from tests.target_process import HIL_REFERENCE_STOP, comanip_run

    out = tmp_path_factory.mktemp("hil-reference")
    proc = comanip_run("--stop-time", str(HIL_REFERENCE_STOP), "--no-plots", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="session")
def host_runs():
    """One run per host and kind of FMU for the whole session (tests/native/host_runs.py)."""
    from tests.native.host_runs import HostRuns

    return HostRuns()
