"""Shared fixtures: the FMUs are built once per session (into the FMU cache folder, reused when up to date); the
in-process reference the HIL tests compare with, once per session."""

import pytest


@pytest.fixture(scope="session")
def fmus():
    from comanip.orchestrator.fmu_build import fmu_paths

    return fmu_paths()


@pytest.fixture(scope="session")
def hil_reference(tmp_path_factory, fmus):
    """The in-process controller FMU: ``comanip run --stop-time 1 --no-plots`` (both modes), its output folder."""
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
