"""The packed .ssp in libcosim (the OSP C++ master, through libcosimpy, in a subprocess) against our master.

libcosim's fixed-step algorithm is a Jacobi scheme: every slave steps from t_k
on the inputs exchanged at t_k, then outputs are transferred.  Our master in
Jacobi mode therefore gives the same trajectories; the only difference is the
time arithmetic: libcosim keeps time as integer nanoseconds and passes
t_k = (k * 100000 ns) / 1e9 and h_k = t_{k+1} - t_k as doubles, ours passes
t_k = k * h and h = 1e-4.  Those differ in the last bit for some k, and the
plant's RK4 and the time-dependent laws (mass, minimum-jerk target) turn that
into differences of ~1e-15 m in x, y and ~1e-13 relative in the forces.  A bare
Jacobi loop on fmpy with libcosim's time rule reproduces libcosim bit for bit;
with our rule it reproduces our master bit for bit.

libcosim reads parameter bindings per component only (ssp_parser.cpp), so the
SSD's system-level binding to paper.ssv is ignored; paper.ssv holds exactly the
FMUs' default values, so for the paper scenario that changes nothing.

Every test runs with both kinds of FMU (tests/native/kinds.py): the pythonfmu FMUs and their native C twins,
one libcosim run per kind for the session (tests/native/host_runs.py); the native FMUs' run equals the
pythonfmu FMUs' run bit for bit.
"""

import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.cosim.metrics import per_cycle_amplification
from comanip.orchestrator.cosim.results import Result
from comanip.orchestrator.system.ssv import read_ssv
from fmpy import read_model_description

from tests.native.hostrun import run_host
from tests.native.hosts_common import (
    STEPS,
    H,
    bind_component_parameters,
    fmpy_jacobi,
    host_metrics,
    make_archive,
)
from tests.native.kinds import KINDS, fmus_of
from tests.optional import import_optional

import_optional("libcosimpy", "the test extras (pip install -e '.[test]': libcosimpy)")
pytestmark = pytest.mark.slow  # the paper's whole 10 s in libcosim (~40 s)

RUNNER = Path(__file__).parent / "native" / "libcosim_run.py"
EXACT_STEPS = 2000  # the bare-loop comparisons (bit for bit; differences start at step 2)


def _libcosim(ssp, out, steps, expect_ok=True):
    def complete():
        return out.exists()  # the runner renames a finished file into place

    run = run_host([sys.executable, RUNNER, ssp, out, steps], [out], complete, timeout=600)
    if not expect_ok:
        return run
    assert run.returncode == 0, (run.stdout + run.stderr)[-3000:]
    assert f"done {steps}" in run.stdout
    return Result.from_csv(out)


@pytest.fixture(scope="module", params=KINDS)
def kind(request):
    return request.param


@pytest.fixture(scope="module")
def fmus(kind):
    """The FMI 2.0 FMUs of the module's kind (instead of the session's pythonfmu ones)."""
    return fmus_of(kind, 2)


def _archive(host_runs, kind, tmp_path_factory):
    return host_runs.get(("ssp", kind, 2), lambda: make_archive(
        tmp_path_factory.mktemp(f"ssp-{kind}") / "comanip.ssp", fmus_of(kind, 2)))


def _paper_run(host_runs, kind, tmp_path_factory):
    """libcosim's run of the packed archive, the paper's whole 10 s: rows t_1 .. t_N (after each step)."""
    return host_runs.get(("libcosim", kind), lambda: _libcosim(
        _archive(host_runs, kind, tmp_path_factory), tmp_path_factory.mktemp("libcosim") / "libcosim.csv", STEPS))


@pytest.fixture(scope="module")
def archive(host_runs, kind, tmp_path_factory):
    return _archive(host_runs, kind, tmp_path_factory)


@pytest.fixture(scope="module")
def libcosim(host_runs, kind, tmp_path_factory):
    return _paper_run(host_runs, kind, tmp_path_factory)


@pytest.fixture(scope="module")
def reference(host_runs):
    return host_runs.reference()


def test_native_fmus_in_libcosim_equal_the_pythonfmu_fmus_bit_for_bit(host_runs, tmp_path_factory):
    runs = {k: _paper_run(host_runs, k, tmp_path_factory) for k in KINDS}
    assert runs["native"].names == runs["pythonfmu"].names
    assert np.array_equal(runs["native"].data, runs["pythonfmu"].data)


def test_archive_carries_the_osp_fixed_step_annotation(archive):
    with zipfile.ZipFile(archive) as z:
        ssd = z.read("SystemStructure.ssd").decode()
        names = set(z.namelist())
    assert 'baseStepSize="0.0001"' in ssd and "osp:FixedStepAlgorithm" in ssd
    assert 'source="resources/paper.ssv"' in ssd
    assert {"resources/ComanipPlant.fmu", "resources/ComanipHuman.fmu", "resources/ComanipController.fmu",
            "resources/paper.ssv"} <= names


def test_libcosim_matches_our_jacobi_master(libcosim, reference):
    assert len(libcosim) == STEPS
    assert np.allclose(libcosim.time, np.arange(1, STEPS + 1) * H, rtol=0, atol=1e-12)
    assert sorted(libcosim.names) == sorted(reference.names)  # every Real output of every component
    ref = {n: reference[n][1:STEPS + 1] for n in reference.names}  # our row k: outputs at t_k
    dx = np.abs(libcosim["Plant.x"] - ref["Plant.x"]).max()
    dy = np.abs(libcosim["Plant.y"] - ref["Plant.y"]).max()
    assert dx < 1e-12 and dy < 1e-12, (dx, dy)
    worst = 0.0
    for name in reference.names[1:]:
        scale = max(1.0, np.abs(ref[name]).max())
        diff = np.abs(libcosim[name] - ref[name]).max()
        worst = max(worst, diff / scale)
        # the controller differentiates velocities (divides by h = 1e-4): last-bit time differences grow 1e4-fold
        assert diff <= 1e-11 * scale, (name, diff, scale)
    print(f"libcosim vs our Jacobi master over {STEPS} steps: |dx| {dx:.2g} m, |dy| {dy:.2g} m, "
          f"worst relative {worst:.2g}")
    assert np.array_equal(libcosim["Controller.phase"], ref["Controller.phase"])


def test_libcosim_runs_the_paper_scenario_stably_with_the_fmus_defaults(libcosim, reference):
    """All 100,000 steps, no SSV applied (libcosim ignores the system-level binding): the FMUs' own defaults."""
    m, full = host_metrics(libcosim, reference)
    assert m["amplification_commanded"] == pytest.approx([3.0, 3.0], abs=0.05)
    for axis in "xy":
        assert np.median(per_cycle_amplification(full, 0.01, 0.005, axis)[1]) == pytest.approx(3.0, abs=0.05)
    assert m["saturated_fraction"] == 0.0 and m["final_error_m"] < 1e-3
    assert np.isfinite(libcosim.data).all()
    assert libcosim["Plant.m_load"][-1] == pytest.approx(10.0 + 40.0 * np.exp(-5.0), rel=1e-9)  # down to 10.3 kg


def test_a_diverging_controller_stops_libcosim_with_its_message(archive, tmp_path):
    """The paper's own controller (delay_steps 0) in libcosim's Jacobi loop at a constant 10 kg diverges: the
    FMU's fault bound makes the step fail, and libcosim stops there with the FMU's message."""
    ssp = bind_component_parameters(archive, tmp_path / "diverging.ssp", {
        "Controller": {"delay_steps": 0}, "Plant": {"m_final": 10.0, "m_delta": 0.0}})
    run = _libcosim(ssp, tmp_path / "diverging.csv", 20000, expect_ok=False)
    text = run.stdout + run.stderr
    assert run.returncode != 0, text[-3000:]
    assert "libcosim: step failed at t = " in text, text[-3000:]
    assert "is beyond the bound 1000 N = 10 F_H_max (estimator diverged)" in text, text[-3000:]
    failed_ns = int(text.split("step failed at t = ")[1].split()[0])
    assert 0.01 < failed_ns * 1e-9 < 0.1


def test_libcosim_is_jacobi_on_its_nanosecond_time_grid(fmus, libcosim, reference, tmp_path):
    """The difference is libcosim's time arithmetic only: reproduce each master bit for bit."""
    step_ns = 100_000

    def libcosim_time(k):
        t = (k * step_ns) / 1e9  # to_double_time_point of an int64 nanosecond count
        return t, ((k + 1) * step_ns) / 1e9 - t  # to_double_duration(h, t_k) = t_{k+1} - t_k

    ns = fmpy_jacobi(fmus, EXACT_STEPS, libcosim_time, tmp_path / "ns")
    for name in libcosim.names[1:]:
        assert np.array_equal(ns[name][1:], libcosim[name][:EXACT_STEPS]), name
    ours = fmpy_jacobi(fmus, EXACT_STEPS, lambda k: (k * H, H), tmp_path / "kh")
    for name in reference.names[1:]:
        assert np.array_equal(ours[name], reference[name][:EXACT_STEPS + 1]), name
    # and the two time rules do differ (else this test would explain nothing)
    assert not np.array_equal(ns["Controller.F_R_x"], ours["Controller.F_R_x"])


def _fmu_defaults(fmus):
    out = {}
    for comp, ident in (("Plant", "ComanipPlant"), ("Human", "ComanipHuman"), ("Controller", "ComanipController")):
        for v in read_model_description(str(fmus[ident])).modelVariables:
            if v.causality == "parameter":
                out[f"{comp}.{v.name}"] = float(v.start)
    return out


def test_paper_ssv_equals_the_fmu_defaults(fmus):
    """So a host that ignores the binding (libcosim, ecos) still runs the paper scenario.

    The FMUs' internal defaults equal paper.ssv exactly: the bare loop above sets
    no parameters and reproduces our master, which sets paper.ssv, bit for bit.
    The modelDescription's start attributes are those values written round-trip
    exact (pythonfmu's own '%.16g' put q2_0 = 2 pi/3 one ulp off; comanip's
    RealWithUnit writes repr), so a host that writes the start values back starts
    exactly there too.
    """
    values = read_ssv(SSP_DIR / "paper.ssv")
    defaults = _fmu_defaults(fmus)
    assert set(values) == set(defaults) - {"Controller.delay_steps"}  # the host's, not the scenario's
    assert [n for n, v in values.items() if float(v) != defaults[n]] == []


def test_libcosim_ignores_the_system_level_binding(archive, libcosim, tmp_path):
    """Bind constant-mass.ssv (m = 50 kg, constant) instead: libcosim still runs the FMUs' m(t) law."""
    other = tmp_path / "constant-mass.ssp"
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(other, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                assert 'source="resources/paper.ssv"' in text
                data = text.replace('source="resources/paper.ssv"', 'source="resources/constant-mass.ssv"').encode()
            dst.writestr(item, data)
    steps = 20
    run = _libcosim(other, tmp_path / "constant-mass.csv", steps)
    assert np.array_equal(run["Plant.m_load"], libcosim["Plant.m_load"][:steps])
    assert run["Plant.m_load"][-1] < 50.0 - 1e-3  # 10 + 40 exp(-t/2), not the bound 50 kg
