"""OMSimulator with the FMI 3.0 FMUs: the packed .ssp of the three for 10 s, and the controller alone.

The same checks as tests/test_hosts_omsimulator.py makes of the FMI 2.0 FMUs (its helpers): OMSimulator's
fixed-step master is Jacobi-like, adds the step up in floating point and clips the last step at the stop
time (a sliver the FMUs' step rule takes as nothing to do, for FMI 3.0 as for FMI 2.0).  Both kinds of FMU
(tests/native/kinds.py): the pythonfmu3 FMUs and their native C twins; the two runs are equal bit for bit.
"""

import numpy as np
import pytest

from tests import omsimulator_support as OMS
from tests.native.hosts_common import STEPS, H, make_archive
from tests.native.kinds import KINDS, fmus_of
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
def reference(host_runs):
    """Our master, Jacobi, ssp/comanip.ssd with paper.ssv (the FMI 2.0 FMUs), 10 s: rows t_0 .. t_N."""
    return host_runs.reference()


@pytest.fixture(scope="module", params=KINDS)
def kind(request):
    return request.param


@pytest.fixture(scope="module")
def fmus3(kind):
    return fmus_of(kind, 3)


def _cli_paper_run(oms, host_runs, kind, tmp_path_factory):
    """The CLI's 10 s run of the packed archive of ``kind``'s FMI 3.0 FMUs: its result file, once per session."""

    def make():
        tmp = tmp_path_factory.mktemp(f"oms3-{kind}")
        archive = make_archive(tmp / "comanip3.ssp", fmus_of(kind, 3))
        cwd = tmp / "run"
        cwd.mkdir()
        run, text, result = _cli(oms, archive, cwd, f"--stopTime={STOP!r}")
        _clean(run, text)
        assert text.count("Loading FMI version 3") == 3, text[-3000:]
        return result

    return host_runs.get(("omsimulator-cli", kind, 3), make)


def test_the_cli_runs_the_fmi3_ssp_for_ten_seconds_like_our_jacobi_master(oms, host_runs, kind, reference,
                                                                          tmp_path_factory):
    result = _cli_paper_run(oms, host_runs, kind, tmp_path_factory)
    times, values = _outputs(result, "comanip.comanip.", reference)
    dx, dy = _agrees_with_reference(times, values, reference)
    print(f"OMSimulator CLI (FMI 3.0 FMUs, {kind}) vs our Jacobi master, {STEPS} steps: |dx| {dx:.2g} m, "
          f"|dy| {dy:.2g} m")


def test_the_native_fmi3_fmus_in_the_cli_equal_the_pythonfmu3_fmus_bit_for_bit(oms, host_runs, tmp_path_factory):
    native, pythonfmu = (OMS.read_mat(_cli_paper_run(oms, host_runs, k, tmp_path_factory))
                         for k in ("native", "pythonfmu"))
    assert sorted(native) == sorted(pythonfmu)
    for name, values in pythonfmu.items():
        assert np.array_equal(native[name], values), name


def test_the_fmi3_controller_runs_alone_in_the_cli(oms, fmus3, tmp_path):
    """0 .. 10 s at h = 1e-4 s, the inputs at their start values: no error, the last point at 10 s (the sliver
    after OMSimulator's added-up steps accepted).  For an FMI 3.0 FMU alone OMSimulator does not take the
    DefaultExperiment's stepSize (it steps 1e-3 s, which the controller runs as 10 h with a warning): h is given."""
    run, text, result = _cli(oms, fmus3["ComanipController"], tmp_path, f"--stopTime={STOP!r}", f"--stepSize={H!r}")
    _clean(run, text)
    rows = OMS.last_per_time(OMS.read_mat(result))
    assert rows["time"][-1] == STOP and len(rows["time"]) == STEPS + 2  # t_0 .. t_N and the sliver
