"""The native twins from the command line: ``comanip run --native``, ``comanip ssp pack --native`` (issue 30, item 2).

End to end, as a user calls them (subprocesses): the run's CSV equals the pythonfmu run's byte for byte,
metrics.json names the implementation of every FMU, a packed native archive carries FMUs that need no
execution tool and runs to the same numbers, and the option's misuses end with one line and exit 2.
"""

import json
import subprocess
import sys
import zipfile

import pytest
from fmpy import read_model_description

COMANIP = [sys.executable, "-m", "comanip"]


def comanip(*args, cwd=None):
    return subprocess.run([*COMANIP, *args], capture_output=True, text=True, timeout=600, cwd=cwd)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{kind: output folder} of a 0.3 s run of the paper scenario, both modes: pythonfmu, native, native controller."""
    out = {}
    for kind, extra in (("pythonfmu", []), ("native", ["--native"]), ("mixed", ["--native", "Controller"])):
        folder = tmp_path_factory.mktemp(kind)
        run = comanip("run", "--stop-time", "0.3", "--no-plots", "--out", str(folder), *extra)
        assert run.returncode == 0, run.stdout + run.stderr
        out[kind] = folder
    return out


@pytest.mark.parametrize("kind", ["native", "mixed"])
def test_comanip_run_native_writes_the_pythonfmu_runs_csv_byte_for_byte(runs, kind):
    for mode in ("es", "baseline"):
        assert (runs[kind] / f"{mode}.csv").read_bytes() == (runs["pythonfmu"] / f"{mode}.csv").read_bytes(), mode


def test_metrics_json_names_the_implementation_of_every_fmu(runs):
    def implementations(kind):
        fmus = json.loads((runs[kind] / "metrics.json").read_text())["provenance"]["fmus"]
        return {comp: f["implementation"] for comp, f in fmus.items()}

    assert implementations("pythonfmu") == dict.fromkeys(("Plant", "Human", "Controller"), "Python (pythonfmu)")
    assert implementations("native") == dict.fromkeys(("Plant", "Human", "Controller"), "native C")
    assert implementations("mixed") == {"Plant": "Python (pythonfmu)", "Human": "Python (pythonfmu)",
                                        "Controller": "native C"}


def test_ssp_pack_native_carries_the_twins_and_runs_to_the_same_numbers(runs, tmp_path):
    archive = tmp_path / "native.ssp"
    pack = comanip("ssp", "pack", "--native", "--out", str(archive))
    assert pack.returncode == 0, pack.stdout + pack.stderr
    assert "validation: ok" in pack.stdout
    with zipfile.ZipFile(archive) as z:
        for name in ("ComanipPlant", "ComanipHuman", "ComanipController"):
            z.extract(f"resources/{name}.fmu", tmp_path)
            md = read_model_description(str(tmp_path / "resources" / f"{name}.fmu"))
            assert md.coSimulation.needsExecutionTool is False, name
    out = tmp_path / "out"
    run = comanip("run", "--ssp", str(archive), "--stop-time", "0.3", "--no-plots", "--out", str(out))
    assert run.returncode == 0, run.stdout + run.stderr
    assert (out / "es.csv").read_bytes() == (runs["pythonfmu"] / "es.csv").read_bytes()


@pytest.mark.parametrize("args, words", [
    (["--native", "Robot"], "--native 'Robot': the system has no component 'Robot'"),
    (["--native", "--ssp", "x.ssp"], "--native runs comanip's own system with the native FMUs"),
])
def test_native_misuse_ends_with_one_line_and_exit_2(tmp_path, args, words):
    (tmp_path / "x.ssp").write_bytes(b"")
    run = comanip("run", "--stop-time", "0.01", "--no-plots", "--out", str(tmp_path / "out"), *args, cwd=tmp_path)
    assert run.returncode == 2, run.stdout + run.stderr
    assert words in run.stderr
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("native, words", [
    (1, "native=1: expected True, False, a component's name or a list of names, not int"),
    ([], "native=[]: names no component"),
    ([3], "native[0]=3: expected a component's name (str), not int"),
    ("Robot", "native 'Robot': the system has no component 'Robot'"),
])
def test_simulate_checks_native_and_names_the_keyword(native, words):
    from comanip.orchestrator.errors import UserError

    import comanip

    with pytest.raises(UserError) as raised:
        comanip.simulate(native=native, stop_time=0.01)
    assert words in str(raised.value)


def test_simulate_takes_one_components_name_as_a_string():
    import comanip

    outcome = comanip.simulate(native="Controller", stop_time=0.01)
    assert outcome.plan.fmus["Controller"].md.coSimulation.needsExecutionTool is False
    assert outcome.plan.fmus["Plant"].md.coSimulation.needsExecutionTool is True


def test_one_kind_never_replaces_the_others_fmus_in_one_out_folder(tmp_path):
    """``comanip build --out DIR`` and ``comanip build --native --out DIR`` write the same file names: each refuses
    (exit 2, one line) to replace an FMU of the other kind, and leaves it as it was."""
    import shutil

    from comanip.orchestrator.fmu_build import fmu_paths
    from comanip.orchestrator.native_build import build_native_fmu, host_platform

    python_dir, native_dir = tmp_path / "python", tmp_path / "native"
    python_dir.mkdir()
    for path in fmu_paths().values():
        shutil.copy2(path, python_dir / path.name)
    native, _ = build_native_fmu("ComanipPlant", native_dir, platforms=[host_platform()])
    before = {p: p.read_bytes() for p in (*python_dir.iterdir(), native)}
    for args, words in ((["build", "--native", "--out", str(python_dir)], "is a pythonfmu FMU (comanip build)"),
                        (["build", "--out", str(native_dir)], "is a native twin (comanip build --native)")):
        run = comanip(*args)
        assert run.returncode == 2, run.stdout + run.stderr
        assert words in run.stderr and "Traceback" not in run.stderr
    assert {p: p.read_bytes() for p in before} == before
    assert sorted(p.name for p in native_dir.iterdir()) == ["ComanipPlant.fmu"]


def test_comanip_info_lists_a_native_fmus_platforms_by_its_binaries_folders(tmp_path):
    """FMI 2.0 and 3.0: every folder under binaries/ (aarch64-linux too, which fmpy's list leaves out), c-code for the
    sources it carries, and whether it runs on this host by the FMI version's own platform name."""
    from comanip.orchestrator.native_build import build_native_fmu

    for fmi, folder in ((2, "linux64"), (3, "x86_64-linux")):
        fmu, _ = build_native_fmu("ComanipHuman", tmp_path / str(fmi), fmi=fmi,
                                  platforms=["x86_64-linux", "aarch64-linux"])
        run = comanip("info", str(fmu), "--json")
        assert run.returncode == 0, run.stdout + run.stderr
        (info,) = json.loads(run.stdout)["components"]
        assert info["platforms"] == ["c-code", "aarch64-linux", folder], info["platforms"]
        assert info["runs_on_this_host"] is True


SWEEP_SPEC = """stop_time = 0.2
[[axis]]
name = "Plant.m_final"
values = [10.0, 14.0]
"""


def test_comanip_sweep_native_gives_the_pythonfmu_sweeps_numbers_and_says_so(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    spec = tmp_path / "mass.toml"
    spec.write_text(SWEEP_SPEC)
    tables = {}
    for kind, extra in (("pythonfmu", []), ("native", ["--native"])):
        table = tmp_path / f"{kind}.parquet"
        run = subprocess.run([*COMANIP, "sweep", str(spec), "--out", str(table), "--workers", "1", "--no-progress",
                              *extra], capture_output=True, text=True, timeout=600, start_new_session=True)
        assert run.returncode == 0, run.stdout + run.stderr
        tables[kind] = pq.read_table(table)
    meta = json.loads(tables["native"].schema.metadata[b"comanip.sweep"])
    assert meta["settings"]["native"] is True
    rows = {kind: sorted(t.to_pylist(), key=lambda r: r["point"]) for kind, t in tables.items()}
    timing = {"wall_time_s", "real_time_factor", "wall_s", "worker", "worker_pid", "worker_points"}
    numbers = [c for c in tables["native"].column_names if c not in timing]
    assert "final_error_m" in numbers and "floquet_radius" in numbers and len(rows["native"]) == 2

    def same(a, b):
        return a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)  # NaN is NaN

    for p, n in zip(rows["pythonfmu"], rows["native"]):
        assert p["status"] == n["status"] == "ok"
        differ = [c for c in numbers if not same(p[c], n[c])]
        assert not differ, {c: (p[c], n[c]) for c in differ}
