"""Shared fixtures: the FMUs are built once per session (into build/fmus, reused when up to date)."""

import pytest


@pytest.fixture(scope="session")
def fmus():
    from orchestrator.fmu_build import fmu_paths

    return fmu_paths()
