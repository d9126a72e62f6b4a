"""OMSimulator (OpenModelica's FMI/SSP tool, what OMEdit runs) as a host: the packed .ssp, each FMU alone, a table.

OMSimulator is built once from the source snapshot (tests/omsimulator_support.py; CI builds it before the
test command).  Its fixed-step master ("oms-ma") is a Jacobi scheme: every component steps from the
values exchanged at t_k, as in our master's Jacobi mode (the controller's default ``delay_steps`` 1 fits
it).  It adds the step up in floating point (t_100000 = 9.999999999990033) and clips the last step at
the stop time (a sliver of 9.97e-12 s, which the FMUs' step rule takes as nothing to do): so its
results differ from our Jacobi master's, whose t_k = k h, in the last bits, ~2e-14 m.

Every run is checked through its log (the CLI exits 0 even when a step fails): no ``error:`` line, no
``info: N errors``, and no algebraic loop (the FMUs declare that no output depends on an input within a
step).  Speeds are in ``benchmarks/omsimulator_runs.py``.

Every test runs with both kinds of FMU (tests/native/kinds.py): the pythonfmu FMUs and their native C twins,
one 10 s run per kind and interface (CLI, API) for the session (tests/native/host_runs.py).
"""

import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from comanip.orchestrator.system.ssd import Component, Connection, Connector, System, ssd_text

from tests import omsimulator_support as OMS
from tests.native.hostrun import clean_env, run_host
from tests.native.hosts_common import STEPS, H, make_archive
from tests.native.kinds import KINDS, fmus_of
from tests.optional import import_optional

pytestmark = pytest.mark.slow  # the paper's whole 10 s, four times
STOP = STEPS * H  # 10 s
COMPONENTS = {"Plant": "ComanipPlant", "Human": "ComanipHuman", "Controller": "ComanipController"}

API_RUN = r"""
import sys
from OMSimulator import SSP
ssp, result, stop, step, finish = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
model = SSP(ssp).instantiate()      # the archive as packed: FMUs, connections, paper.ssv applied
model.setResultFile(result)
model.setFixedStepSize(step)        # the API ignores the SSD's step size (its default is 1e-3 s)
model.setStopTime(stop)
model.initialize()
try:
    model.simulate()                # raises RuntimeError if a step fails
    print("simulated", flush=True)
finally:
    if finish == "terminate":       # else OMSimulator's static destructor terminates the model at exit()
        model.terminate()
        model.delete()
"""


@pytest.fixture(scope="module")
def oms(request, tmp_path_factory):
    import_optional("scipy", "scipy (a dependency of comanip: pip install -e .)")  # MAT results
    cache = getattr(request.config, "cache", None)
    return OMS.omsimulator_build(cache if cache is not None else OMS.RepositoryCache())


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


@pytest.fixture(scope="module")
def archive(host_runs, kind, tmp_path_factory):
    return _archive(host_runs, kind, tmp_path_factory)


@pytest.fixture(scope="module")
def reference(host_runs):
    """Our master, Jacobi, ssp/comanip.ssd with paper.ssv, 10 s: rows t_0 .. t_N."""
    return host_runs.reference()


def _cli(oms, target, cwd, *options, timeout=600):
    """OMSimulator's CLI on ``target`` (an .ssp or .fmu) in ``cwd``, a clean environment: (run, log text)."""
    result = Path(cwd) / "r.mat"
    run = run_host([oms.cli, target, *options, f"--resultFile={result}"], [result], result.exists, cwd=cwd,
                   env=clean_env(), timeout=timeout)
    return run, run.stdout + run.stderr, result


def _api(oms, archive, cwd, stop, finish="terminate", timeout=600):
    """OMSimulator's Python API on ``archive`` in a child process: (run, log text, result file)."""
    import_optional("lxml", "lxml (OMSimulator's Python package needs it: pip install -e '.[test]')")
    result = Path(cwd) / "r.mat"
    tmp = Path(cwd) / "tmp"  # where the API extracts the archive (and leaves an empty folder per instantiate)
    tmp.mkdir(exist_ok=True)
    env = oms.env(TMPDIR=str(tmp))
    run = run_host([sys.executable, "-c", API_RUN, archive, result, repr(stop), repr(H), finish], [result],
                   result.exists, cwd=cwd, env=env, timeout=timeout)
    return run, run.stdout + run.stderr, result


def _clean(run, text):
    assert run.returncode == 0, text[-3000:]
    assert OMS.failures(text) == [], text[-3000:]
    assert "Alg. loop" not in text, text[-3000:]  # truthful dependencies: nothing is fed through within a step


def _outputs(result, prefix, reference):
    """{'Plant.x': values at t_0, t_1, ...} of the reference's outputs, from an OMSimulator result."""
    rows = OMS.last_per_time(OMS.read_mat(result))
    return rows["time"], {name: rows[prefix + name] for name in reference.names[1:]}


def _agrees_with_reference(times, values, reference):
    """The first 100,001 points are t_k ~ k h (within 1e-11 s); the last is the sliver's, t = 10 s exactly."""
    n = STEPS + 1
    assert len(times) == n + 1 and times[-1] == STOP, (len(times), times[-3:])
    assert np.abs(times[:n] - reference.time).max() < 1e-10
    ref = {name: reference[name] for name in values}
    dx = np.abs(values["Plant.x"][:n] - ref["Plant.x"]).max()
    dy = np.abs(values["Plant.y"][:n] - ref["Plant.y"]).max()
    assert dx < 1e-9 and dy < 1e-9, (dx, dy)
    for name, got in values.items():
        scale = max(1.0, np.abs(ref[name]).max())
        assert np.abs(got[:n] - ref[name]).max() <= 1e-9 * scale, name
        # the sliver step at the end (1e-11 s) moves the plant by nothing measurable, the samplers not at all
        assert abs(got[-1] - ref[name][-1]) <= 1e-9 * scale, name
    assert np.array_equal(values["Controller.phase"][:n], ref["Controller.phase"])
    return dx, dy


def _cli_paper_run(oms, host_runs, kind, tmp_path_factory):
    """The CLI's 10 s run of the packed archive of ``kind``'s FMUs (its result file), once per session."""

    def make():
        cwd = tmp_path_factory.mktemp("oms-cli")
        run, text, result = _cli(oms, _archive(host_runs, kind, tmp_path_factory), cwd, f"--stopTime={STOP!r}")
        _clean(run, text)
        assert [p.name for p in cwd.iterdir()] == ["r.mat"]  # its extraction folder removed
        return result

    return host_runs.get(("omsimulator-cli", kind, 2), make)


def _api_paper_run(oms, host_runs, kind, tmp_path_factory):
    def make():
        cwd = tmp_path_factory.mktemp("oms-api")
        run, text, result = _api(oms, _archive(host_runs, kind, tmp_path_factory), cwd, STOP)
        _clean(run, text)
        assert "simulated" in run.stdout
        return result

    return host_runs.get(("omsimulator-api", kind, 2), make)


@pytest.fixture(scope="module")
def cli_run(oms, host_runs, kind, tmp_path_factory):
    return _cli_paper_run(oms, host_runs, kind, tmp_path_factory)


@pytest.fixture(scope="module")
def api_run(oms, host_runs, kind, tmp_path_factory):
    return _api_paper_run(oms, host_runs, kind, tmp_path_factory)


@pytest.mark.parametrize("interface", ["cli", "api"])
def test_native_fmus_in_omsimulator_equal_the_pythonfmu_fmus_bit_for_bit(oms, host_runs, interface,
                                                                         tmp_path_factory):
    run = _cli_paper_run if interface == "cli" else _api_paper_run
    native, pythonfmu = (OMS.read_mat(run(oms, host_runs, k, tmp_path_factory)) for k in ("native", "pythonfmu"))
    assert sorted(native) == sorted(pythonfmu)
    for name, values in pythonfmu.items():
        assert np.array_equal(native[name], values), name


def test_the_cli_runs_the_packed_ssp_as_packed_for_ten_seconds_like_our_jacobi_master(cli_run, reference):
    times, values = _outputs(cli_run, "comanip.comanip.", reference)
    dx, dy = _agrees_with_reference(times, values, reference)
    print(f"OMSimulator CLI vs our Jacobi master, {STEPS} steps: |dx| {dx:.2g} m, |dy| {dy:.2g} m")


def test_the_python_api_runs_the_packed_ssp_for_ten_seconds_like_the_cli(api_run, cli_run, reference):
    times, values = _outputs(api_run, "comanip.", reference)
    _agrees_with_reference(times, values, reference)
    _, cli = _outputs(cli_run, "comanip.comanip.", reference)
    for name in values:  # the same master and time rule: the same numbers
        assert np.array_equal(values[name], cli[name]), name


def test_omsimulator_applies_the_system_level_parameter_set(oms, archive, tmp_path):
    """Unlike libcosim and ecos: bind constant-mass.ssv (50 kg, m_delta = 0) instead of paper.ssv."""
    other = tmp_path / "constant-mass.ssp"
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(other, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                data = data.replace(b'source="resources/paper.ssv"', b'source="resources/constant-mass.ssv"')
            dst.writestr(item, data)
    run, text, result = _cli(oms, other, tmp_path, "--stopTime=0.01")
    _clean(run, text)
    mass = OMS.read_mat(result)["comanip.comanip.Plant.m_load"]
    assert np.all(mass == 50.0)


def _without_dependencies(archive, out):
    """A copy of ``archive`` whose FMUs declare no dependencies (as pythonfmu writes them): all on all inputs."""
    with zipfile.ZipFile(archive) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename.endswith(".fmu"):
                data = _strip_dependencies(data)
            dst.writestr(item, data)
    return out


def _strip_dependencies(fmu_bytes):
    import io

    buffer = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(fmu_bytes)) as src, zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                assert data.count(b' dependencies=""') >= 4
                data = data.replace(b' dependencies=""', b"")
            dst.writestr(item, data)
    return buffer.getvalue()


def test_without_the_declared_dependencies_omsimulator_solves_a_false_algebraic_loop(oms, archive, tmp_path):
    """What the FMUs' ``dependencies=""`` removes (so the check in the other runs can see it)."""
    run, text, _ = _cli(oms, _without_dependencies(archive, tmp_path / "no-deps.ssp"), tmp_path, "--stopTime=0.01")
    assert run.returncode == 0 and OMS.failures(text) == [], text[-3000:]
    assert "Alg. loop" in text, text[-3000:]


def test_a_python_host_that_skips_terminate_exits_cleanly(oms, archive, tmp_path):
    """OMSimulator terminates the model from a static destructor at exit(), after Python is finalised and the
    FMUs' exit handler has run: every FMI call is then a no-op (exit 139 with pythonfmu's wrapper alone)."""
    run, text, _ = _api(oms, archive, tmp_path, 0.01, finish="leave")
    assert run.returncode == 0, text[-3000:]
    assert "simulated" in run.stdout and OMS.failures(text) == [], text[-3000:]


@pytest.mark.parametrize("component", list(COMPONENTS))
def test_each_fmu_runs_alone_for_ten_seconds_like_fmpy(oms, fmus, component, tmp_path):
    """The CLI's one-FMU path (its DefaultExperiment: 0 .. 10 s at 1e-4 s), the inputs at their start values."""
    from fmpy import simulate_fmu

    fmu = fmus[COMPONENTS[component]]
    run, text, result = _cli(oms, fmu, tmp_path, f"--stopTime={STOP!r}")
    _clean(run, text)
    rows = OMS.last_per_time(OMS.read_mat(result))
    ref = simulate_fmu(str(fmu), stop_time=STOP, step_size=H, output_interval=H)
    n = len(ref)
    assert len(rows["time"]) == n + 1 and rows["time"][-1] == STOP  # and the sliver
    for name in ref.dtype.names[1:]:
        scale = max(1.0, np.abs(ref[name]).max())
        assert np.abs(rows[name][:n] - ref[name]).max() <= 1e-9 * scale, name


def _table_fed_controller(fmu, reference, folder):
    """An .ssp of the controller fed by a CSV table of our Jacobi run's plant signals (OMSimulator's table
    component); the table's times are OMSimulator's own communication points, so it is read, not interpolated."""
    names = ("q1", "q2", "dq1", "dq2")
    times = OMS.oms_times(STOP, H)  # 100,002 points: ... t_100000 = 9.999999999990033, then 10.0
    plant = np.column_stack([reference[f"Plant.{n}"] for n in names])
    plant = np.vstack([plant, plant[-1:]])  # the sliver's end: the last values held
    table = "time," + ",".join(names) + "\n" + "".join(
        ",".join(repr(float(v)) for v in (t, *row)) + "\n" for t, row in zip(times, plant))
    system = System(name="table_fed", stop_time=STOP, step_size=H)
    system.components["Table"] = Component("Table", "resources/plant.csv", type="application/table",
                                           connectors={n: Connector(n, "output", "Real") for n in names})
    system.components["Controller"] = Component("Controller", "resources/ComanipController.fmu", connectors={
        n: Connector(n, "input", "Real") for n in names})
    system.connections = [Connection("Table", n, "Controller", n) for n in names]
    path = folder / "table-fed.ssp"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd_text(system))
        z.writestr("resources/plant.csv", table)
        z.write(fmu, "resources/ComanipController.fmu")
    return path


def test_the_controller_alone_fed_from_a_csv_reproduces_our_jacobi_runs_controller(oms, fmus, reference, tmp_path):
    ssp = _table_fed_controller(fmus["ComanipController"], reference, tmp_path)
    run, text, result = _cli(oms, ssp, tmp_path, f"--stopTime={STOP!r}")
    _clean(run, text)
    rows = OMS.last_per_time(OMS.read_mat(result))
    n = STEPS + 1
    for name in ("tau1", "tau2", "F_hat_x", "F_hat_y", "F_R_x", "F_R_y", "phase"):
        got, want = rows[f"table_fed.table_fed.Controller.{name}"], reference[f"Controller.{name}"]
        scale = max(1.0, np.abs(want).max())
        # the outputs at t_k+1 come from the samples at t_k, as in the Jacobi run's row k + 1
        assert np.abs(got[1:n] - want[1:n]).max() <= 1e-12 * scale, name
        assert got[-1] == got[-2], name  # the sliver step changes nothing


def test_failures_reads_what_the_cli_prints_when_a_step_fails():
    """The CLI's exit status is 0 after a failed step: ``failures`` must catch its log lines."""
    text = ("info:    Result file: r.mat (bufferSize=1)\n"
            "error:   [fmi2logger] [fmi2Error] Controller/comanip.step: Controller: communication step ...\n"
            "error:   [stepUntil] fmi2_doStep failed for FMU \"comanip.comanip.Controller\"\n"
            "info:    0 warnings\ninfo:    2 errors\n")
    assert len(OMS.failures(text)) == 3
    assert OMS.failures("info:    1 warnings\ninfo:    0 errors\n") == []
