"""OMSimulator with the FMI 3.0 FMUs: the packed .ssp of the three for 10 s, and the controller alone.

The same checks as tests/test_hosts_omsimulator.py makes of the FMI 2.0 FMUs (its helpers): OMSimulator's
fixed-step master is Jacobi-like, adds the step up in floating point and clips the last step at the stop
time (a sliver the FMUs' step rule takes as nothing to do, for FMI 3.0 as for FMI 2.0).
"""

import pytest

from tests import omsimulator_support as OMS
from tests.native.hosts_common import STEPS, H, jacobi_reference, make_archive
from tests.optional import import_optional
from tests.test_hosts_omsimulator import STOP, _agrees_with_reference, _clean, _cli, _outputs

pytestmark = pytest.mark.slow  # the paper's whole 10 s
pytest.importorskip("pythonfmu3", reason="the FMI 3.0 FMUs are built with pythonfmu3 (pip install pythonfmu3)")


@pytest.fixture(scope="module")
def oms(request):
    import_optional("scipy", "scipy (a dependency of comanip: pip install -e .)")  # MAT results
    cache = getattr(request.config, "cache", None)
    return OMS.omsimulator_build(cache if cache is not None else OMS.RepositoryCache())


@pytest.fixture(scope="module")
def reference():
    """Our master, Jacobi, ssp/comanip.ssd with paper.ssv (the FMI 2.0 FMUs), 10 s: rows t_0 .. t_N."""
    return jacobi_reference(STEPS)


@pytest.fixture(scope="module")
def fmus3():
    from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR, build_fmus

    return {name: path for name, (path, _) in build_fmus(DEFAULT_FMU_DIR, fmi=3).items()}


def test_the_cli_runs_the_fmi3_ssp_for_ten_seconds_like_our_jacobi_master(oms, fmus3, reference, tmp_path):
    archive = make_archive(tmp_path / "comanip3.ssp", fmus3)
    cwd = tmp_path / "run"
    cwd.mkdir()
    run, text, result = _cli(oms, archive, cwd, f"--stopTime={STOP!r}")
    _clean(run, text)
    assert text.count("Loading FMI version 3") == 3, text[-3000:]
    times, values = _outputs(result, "comanip.comanip.", reference)
    dx, dy = _agrees_with_reference(times, values, reference)
    print(f"OMSimulator CLI (FMI 3.0 FMUs) vs our Jacobi master, {STEPS} steps: |dx| {dx:.2g} m, |dy| {dy:.2g} m")


def test_the_fmi3_controller_runs_alone_in_the_cli(oms, fmus3, tmp_path):
    """0 .. 10 s at h = 1e-4 s, the inputs at their start values: no error, the last point at 10 s (the sliver
    after OMSimulator's added-up steps accepted).  For an FMI 3.0 FMU alone OMSimulator does not take the
    DefaultExperiment's stepSize (it steps 1e-3 s, which the controller runs as 10 h with a warning): h is given."""
    run, text, result = _cli(oms, fmus3["ComanipController"], tmp_path, f"--stopTime={STOP!r}", f"--stepSize={H!r}")
    _clean(run, text)
    rows = OMS.last_per_time(OMS.read_mat(result))
    assert rows["time"][-1] == STOP and len(rows["time"]) == STEPS + 2  # t_0 .. t_N and the sliver
