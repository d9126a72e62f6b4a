"""The FMUs in native (C/C++) hosts that have no Python of their own, without LD_PRELOAD.

(a) A minimal C host (tests/native/fmi2_host.c, built here with gcc) drives the
controller FMU from recorded plant outputs, in a clean environment; its outputs
must equal the numerical core's and fmpy's bit for bit.  The shim in front of
pythonfmu's wrapper loads libpython and points the embedded interpreter at the
installation the FMU was built with; the tests cover a foreign ``python3`` first
on PATH (which used to take the interpreter's stdlib) and the soname fallback.
A second C host (tests/native/fmi2_reload_host.c) unloads and reloads one copy of
an FMU while another runs.
(b) The ``ecos`` command-line host (from ecospy) runs the packed .ssp headless.

The tests that are not about pythonfmu's shim run with both kinds of FMU (tests/native/kinds.py): the
pythonfmu FMUs and their native C twins (one ecos run per kind for the session, tests/native/host_runs.py).
"""

import os
import shutil
import stat
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from comanip.orchestrator.cosim.closed_loop import OUTPUTS, simulate_closed_loop
from comanip.orchestrator.cosim.metrics import mode_metrics, per_cycle_amplification
from comanip.orchestrator.cosim.results import Result
from comanip.orchestrator.fmu_build import shim_command
from fmpy import read_model_description

from tests.fmu_driver import Driven
from tests.native.hostrun import clean_env, run_host
from tests.native.hosts_common import STEPS, H, make_archive
from tests.native.kinds import KINDS, fmus_of
from tests.optional import c_compiler, import_optional, unavailable

NATIVE = Path(__file__).parent / "native"
CTRL_STEPS = 3000  # 0.3 s: 30 estimate/amplify cycles
INPUTS = ("q1", "q2", "dq1", "dq2")
CTRL_OUTPUTS = OUTPUTS["Controller"]


def _fmi_include():
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def _needed(path):
    """DT_NEEDED entries of an ELF file (readelf comes with gcc's binutils)."""
    out = subprocess.run(["readelf", "-d", str(path)], capture_output=True, text=True, check=True).stdout
    return [line.split("[", 1)[1].rstrip("]") for line in out.splitlines() if "(NEEDED)" in line]


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = c_compiler()
    exe = tmp_path_factory.mktemp("native_host") / "fmi2_host"
    subprocess.run([cc, "-O2", "-Wall", "-Wextra", "-Werror", f"-I{_fmi_include()}", "-o", str(exe),
                    str(NATIVE / "fmi2_host.c"), "-ldl"], check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def controller(fmus, tmp_path_factory):
    """The controller FMU extracted: (folder, model description)."""
    folder = tmp_path_factory.mktemp("controller_fmu")
    with zipfile.ZipFile(fmus["ComanipController"]) as z:
        z.extractall(folder)
    return folder, read_model_description(str(fmus["ComanipController"]))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The core closed loop (Jacobi, as a native host steps: the FMU's default delay_steps = 1 is its delay),
    a CSV of the plant outputs the controller samples, and the controller outputs of each step.

    A Jacobi row at t_k holds the controller outputs computed at t_{k-1}: step k's are row k + 1.
    """
    core = simulate_closed_loop(stop_time=(CTRL_STEPS + 1) * H, scheme="jacobi")
    want = np.column_stack([core[f"Controller.{n}"][1:CTRL_STEPS + 1] for n in CTRL_OUTPUTS])
    path = tmp_path_factory.mktemp("recorded") / "inputs.csv"
    table = np.column_stack([core[f"Plant.{n}"][:CTRL_STEPS] for n in INPUTS])
    path.write_text(",".join(INPUTS) + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in table)
                    + "\n")
    return core, path, want


def _run_native(host, folder, md, inputs_csv, out_csv, env, binary=None, steps=CTRL_STEPS):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    binary = binary or folder / "binaries" / "linux64" / "ComanipController.so"
    cmd = [host, binary, folder, md.guid, repr(H), ",".join(str(vr[n]) for n in INPUTS),
           ",".join(str(vr[n]) for n in CTRL_OUTPUTS), inputs_csv, out_csv]

    def complete():
        return out_csv.exists() and len(out_csv.read_text().splitlines()) == steps + 1

    run = run_host(cmd, [out_csv], complete, env=env, timeout=120)
    return run, (np.loadtxt(out_csv, delimiter=",", skiprows=1, ndmin=2) if complete() else None)


def _short_inputs(recorded, tmp_path, steps):
    path = tmp_path / "inputs_short.csv"
    path.write_text("\n".join(recorded[1].read_text().splitlines()[:steps + 1]) + "\n")
    return path


def test_host_and_shim_do_not_link_python(host, controller):
    folder, _ = controller
    assert not any("python" in n for n in _needed(host)), _needed(host)
    shim = folder / "binaries" / "linux64" / "ComanipController.so"
    assert not any("python" in n for n in _needed(shim))  # it dlopens libpython at run time
    # nor refers to a Python symbol directly (PyConfig's functions too are looked up with dlsym): one would
    # make the dlopen of the FMU fail in a host without Python, before the shim could load libpython
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(shim)], capture_output=True, text=True,
                               check=True).stdout.split()
    assert undefined and not [s for s in undefined if s.startswith(("Py", "_Py"))], undefined


@pytest.mark.parametrize("kind", KINDS)
def test_controller_in_native_host_equals_core_and_fmpy(host, kind, recorded, tmp_path):
    fmu = fmus_of(kind, 2)["ComanipController"]
    folder = tmp_path / "controller_fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    md = read_model_description(str(fmu))
    core, inputs, want = recorded
    out = tmp_path / "native.csv"
    run, got = _run_native(host, folder, md, inputs, out, clean_env())
    assert run.returncode == 0, run.stderr[-2000:]
    assert f"{CTRL_STEPS} steps" in run.stderr
    assert np.array_equal(got[:, 0], np.arange(CTRL_STEPS) * H)
    assert np.array_equal(got[:, 1:], want), np.abs(got[:, 1:] - want).max()  # bit for bit
    d = Driven(str(folder), unzipdir=str(folder))  # the same extracted FMU, through fmpy in this process
    try:
        via_fmpy = d.run({n: core[f"Plant.{n}"][:CTRL_STEPS] for n in INPUTS}, list(CTRL_OUTPUTS))
    finally:
        d.close()
    assert np.array_equal(got[:, 1:], via_fmpy)
    assert set(np.unique(got[:, 1 + CTRL_OUTPUTS.index("phase")])) == {0.0, 1.0}  # both phases ran


def test_native_host_ignores_a_foreign_python3_on_path(host, controller, recorded, tmp_path):
    """A 'python3' earlier on PATH with its own lib/python3.X/os.py must not become the interpreter's home.

    Without the shim's interpreter configuration (PyConfig home, fmus/native/load_libpython.c) the
    embedded interpreter (pythonfmu calls Py_Initialize with program name "python3") took this prefix and died with
    "No module named 'encodings'" (here) or "No module named 'math'" (with
    Debian's /usr/bin/python3 first on PATH and a pyenv-built FMU).
    """
    folder, md = controller
    xy = f"{sys.version_info[0]}.{sys.version_info[1]}"
    fake = tmp_path / "foreign"
    (fake / "bin").mkdir(parents=True)
    (fake / "lib" / f"python{xy}" / "lib-dynload").mkdir(parents=True)
    (fake / "lib" / f"python{xy}" / "os.py").write_text("")
    python3 = fake / "bin" / "python3"
    python3.write_text("#!/bin/sh\nexit 1\n")
    python3.chmod(python3.stat().st_mode | stat.S_IXUSR)
    steps = 200
    inputs = _short_inputs(recorded, tmp_path, steps)
    out = tmp_path / "foreign.csv"
    run, got = _run_native(host, folder, md, inputs, out, clean_env(PATH=f"{fake / 'bin'}:/usr/bin:/bin"),
                           steps=steps)
    assert run.returncode == 0, run.stderr[-2000:]
    want = recorded[2][:steps]
    assert np.array_equal(got[:, 1:], want)


def test_native_host_unloads_and_reloads_an_fmu_while_another_runs(host, fmus, tmp_path):
    """Two copies of the plant FMU; one is freed, dlclosed and loaded again while the other keeps stepping.

    The shim releases pythonfmu's interpreter state at process exit only (its fix for
    the abort at exit, issue 13).  Released at dlclose instead (an atexit handler in an
    unpinned shim runs then), it finalised the interpreter under the other copy and this
    host died with SIGSEGV.  The reloaded copy must compute what the other one did, and
    the process must exit cleanly.
    """
    exe = host.parent / "fmi2_reload_host"
    subprocess.run(["gcc", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{_fmi_include()}", "-o", str(exe),
                    str(NATIVE / "fmi2_reload_host.c"), "-ldl"], check=True, capture_output=True, text=True)
    md = read_model_description(str(fmus["ComanipPlant"]))
    m_load = next(v.valueReference for v in md.modelVariables if v.name == "m_load")  # varies with time
    copies = []
    for name in ("a", "b"):
        folder = tmp_path / name
        with zipfile.ZipFile(fmus["ComanipPlant"]) as z:
            z.extractall(folder)
        copies += [folder / "binaries" / "linux64" / "ComanipPlant.so", folder]
    run = subprocess.run([str(exe), *map(str, copies), md.guid, repr(H), str(m_load)], env=clean_env(),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, (run.returncode, run.stderr[-2000:])  # a signal death is negative
    assert "fmi2_reload_host: ok" in run.stderr, run.stderr[-2000:]


def _shim_variant(controller, tmp_path, name, path, soname):
    """A copy of the extracted controller FMU whose shim was built with another libpython path/soname."""
    folder, _ = controller
    moved = tmp_path / name
    shutil.copytree(folder, moved)
    binary = moved / "binaries" / "linux64" / "ComanipController.so"
    c_compiler()
    subprocess.run(shim_command(binary, path, soname), check=True, capture_output=True, text=True)
    return moved


def _loaded_libpython(stderr):
    """The libpython the dynamic loader initialised (LD_DEBUG=files output)."""
    found = [line.split("calling init:", 1)[1].strip() for line in stderr.splitlines()
             if "calling init:" in line and "libpython" in line]
    return found[0] if found else None


def test_soname_fallback_through_ld_library_path(host, controller, recorded, tmp_path):
    """Build-time libpython path gone: the shim loads the soname, LD_LIBRARY_PATH first, then ld.so.cache."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        pytest.skip("this Python has no shared libpython")
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    moved = _shim_variant(controller, tmp_path, "moved", f"/nonexistent/lib/{soname}", soname)
    md = controller[1]
    steps = 100
    inputs = _short_inputs(recorded, tmp_path, steps)
    want = recorded[2][:steps]

    out = tmp_path / "soname.csv"
    run, got = _run_native(host, moved, md, inputs, out, clean_env(LD_LIBRARY_PATH=libdir, LD_DEBUG="files"),
                           steps=steps)
    assert run.returncode == 0, run.stderr[-2000:]
    assert os.path.realpath(_loaded_libpython(run.stderr)) == os.path.realpath(Path(libdir) / soname)
    assert np.array_equal(got[:, 1:], want)

    # without LD_LIBRARY_PATH: whatever ld.so.cache has under that soname (here: the distribution's Python of
    # the same minor version, if installed), else the clear error
    cached = subprocess.run(["/sbin/ldconfig", "-p"], capture_output=True, text=True).stdout
    out = tmp_path / "cache.csv"
    run, got = _run_native(host, moved, md, inputs, out, clean_env(LD_DEBUG="files"), steps=steps)
    if f"{soname} " in cached:
        assert run.returncode == 0, run.stderr[-2000:]
        assert _loaded_libpython(run.stderr) is not None
        assert np.array_equal(got[:, 1:], want)  # another build of the same Python minor version: same floats
    else:
        assert run.returncode == 4 and "cannot load the Python library" in run.stderr


def test_clear_error_when_no_libpython_can_be_loaded(host, controller, recorded, tmp_path):
    missing = "/nonexistent/lib/libpython3.99-comanip-test.so.1.0"
    moved = _shim_variant(controller, tmp_path, "nopython", missing, "libpython3.99-comanip-test.so.1.0")
    inputs = _short_inputs(recorded, tmp_path, 10)
    out = tmp_path / "none.csv"
    run, got = _run_native(host, moved, controller[1], inputs, out, clean_env(), steps=10)
    assert run.returncode == 4, run.stderr[-2000:]  # fmi2Instantiate returned NULL, the host says so
    assert got is None
    assert f"cannot load the Python library the FMU was built for ({missing})" in run.stderr
    assert "install that Python or put its lib folder on LD_LIBRARY_PATH" in run.stderr
    assert "fmi2Instantiate returned NULL" in run.stderr


# ------------------------------------------------------------------ ecos


def _ecos_binaries(tmp_path):
    """ecospy's ecos CLI (shipped without the execute bit) copied and made executable; skip if it cannot run."""
    ecospy = import_optional("ecospy", "the test extras (ecospy) and Debian's libtbb12")
    src = Path(ecospy.__file__).parent / "binaries"
    if not (src / "ecos").exists():
        unavailable(f"ecospy has no Linux ecos binary in {src}")
    dest = tmp_path / "ecos_bin"
    dest.mkdir()
    for name in ("ecos", "proxyfmu", "libecosc.so"):
        if (src / name).exists():
            shutil.copy2(src / name, dest / name)
            (dest / name).chmod(0o755)
    ldd = subprocess.run(["ldd", str(dest / "ecos")], capture_output=True, text=True).stdout
    missing = [line.split()[0] for line in ldd.splitlines() if "not found" in line]
    if missing:
        unavailable(f"the ecos binary cannot run here: missing {', '.join(missing)} (Debian: libtbb12)")
    return dest / "ecos"


def _read_ecos_csv(path):
    """ecos's CSV: 'iterations, time, Instance::var[REAL], ...' -> ({'Instance.var': column}, data)."""
    with open(path) as f:
        header = [h.strip() for h in f.readline().split(",")]
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    columns = {}
    for i, h in enumerate(header):
        if "::" in h:
            columns[h.split("[")[0].replace("::", ".")] = i
    return columns, data


@pytest.fixture(scope="module")
def reference(host_runs):
    return host_runs.reference()


def _ecos_paper_run(host_runs, kind, tmp_path_factory):
    """ecos's run of the packed .ssp of ``kind``'s FMUs, the paper's 10 s: (columns, data), once per session."""

    def make():
        tmp = tmp_path_factory.mktemp(f"ecos-{kind}")
        ecos = _ecos_binaries(tmp)
        ssp = make_archive(tmp / "comanip.ssp", fmus_of(kind, 2))
        work = tmp / "ecos_run"
        work.mkdir()
        out = work / "comanip.csv"  # ecos names the CSV after the system and writes it into its working folder

        def complete():
            return out.exists() and len(out.read_text().splitlines()) == STEPS + 2  # header, t_0 .. t_N

        cmd = [ecos, "simulate", "--path", ssp, "--stopTime", repr(STEPS * H), "--stepSize", repr(H), "-l", "info"]
        run = run_host(cmd, [out], complete, cwd=work, env=clean_env(), timeout=600)
        assert run.returncode == 0, (run.stdout + run.stderr)[-3000:]
        assert complete(), (run.stdout + run.stderr)[-3000:]
        return _read_ecos_csv(out)

    return host_runs.get(("ecos", kind), make)


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_ecos_cli_runs_the_packed_ssp_like_our_jacobi_master(host_runs, kind, reference, tmp_path_factory):
    """The paper's whole 10 s (all 100,000 steps) with the FMUs' defaults: ecos applies no parameter set."""
    columns, data = _ecos_paper_run(host_runs, kind, tmp_path_factory)
    assert np.array_equal(data[:, 0], np.arange(STEPS + 1))  # iterations
    assert abs(data[-1, 1] - STEPS * H) < 1e-9
    # ecos prints values with std::to_string, i.e. %f: 6 decimals, so agreement to 5e-7 is agreement to print
    # precision; on top, 1e-12 relative for ecos's own time points (t += h, a running sum) -- libcosim, whose
    # time points also differ from our k*h in the last bit, agrees to 3e-13 relative.  Every output of every
    # component, every row t_0 .. t_N (ecos's row k: after k steps).
    compared = 0
    for name in reference.names[1:]:
        assert name in columns, name
        want = reference[name][:STEPS + 1]
        diff = np.abs(data[:, columns[name]] - want).max()
        assert diff <= 5.0e-7 + 1e-12 * max(1.0, np.abs(want).max()), (name, diff)
        compared += 1
    assert compared == sum(len(v) for v in OUTPUTS.values())
    assert np.array_equal(data[:, columns["Controller.phase"]], reference["Controller.phase"][:STEPS + 1])
    # and the paper's claims hold in ecos's own numbers
    names = reference.names  # ecos's rows are t_0 .. t_N, as ours
    ecos_rows = Result(names, np.column_stack([data[:, 1]] + [data[:, columns[n]] for n in names[1:]]))
    m = mode_metrics(ecos_rows, 0.01, 0.005, 100.0)
    assert m["amplification_commanded"] == pytest.approx([3.0, 3.0], abs=0.05)
    for axis in "xy":
        assert np.median(per_cycle_amplification(ecos_rows, 0.01, 0.005, axis)[1]) == pytest.approx(3.0, abs=0.05)
    assert m["saturated_fraction"] == 0.0 and m["final_error_m"] < 1e-3


@pytest.mark.slow
def test_native_fmus_in_ecos_print_what_the_pythonfmu_fmus_print(host_runs, tmp_path_factory):
    """ecos's CSV of the two kinds' runs, every value as ecos prints it (6 decimals)."""
    (columns, native), (columns_p, pythonfmu) = (_ecos_paper_run(host_runs, k, tmp_path_factory)
                                                 for k in ("native", "pythonfmu"))
    assert columns == columns_p
    assert np.array_equal(native, pythonfmu)


@pytest.mark.parametrize("kind", KINDS)
def test_a_diverging_controller_in_ecos_leaves_nan_not_plausible_numbers(kind, tmp_path):
    """ecos 0.7.2 drops fmi2DoStep's status (src/ecos/fmi/fmi_model_instance.hpp: ``slave_->step(...)``), so no
    FMU can stop it.  The paper's own controller (delay_steps 0) at a constant 10 kg diverges in its Jacobi
    loop; the fault bound fails the step, and from then on the controller's outputs are NaN."""
    _ecos_binaries(tmp_path)  # skips with the reason where ecos cannot run (libtbb12)
    ssp = make_archive(tmp_path / "comanip.ssp", fmus_of(kind, 2))
    out = tmp_path / "ecos_diverging.csv"
    cmd = [sys.executable, NATIVE / "ecos_run.py", ssp, out, 2000, "Controller::delay_steps=0",
           "Plant::m_final=10.0", "Plant::m_delta=0.0"]
    run = run_host(cmd, [out], out.exists, env=None, timeout=300)
    assert run.returncode == 0 and "done 2000" in run.stdout, (run.stdout + run.stderr)[-3000:]
    r = Result.from_csv(out)
    bad = ~np.isfinite(r["Controller.F_hat_x"])
    assert bad.any(), "the divergence went unnoticed"
    first = int(np.argmax(bad))
    assert 0.01 < r.time[first] < 0.1  # measured: 33 ms
    assert bad[first:].all()  # failed for good
    assert np.isfinite(r.data[:first]).all()
    assert np.abs(r["Controller.F_hat_x"][:first]).max() <= 1000.0  # the bound: 10 F_H_max


@pytest.mark.parametrize("kind", KINDS)
def test_ecos_applies_no_system_level_parameter_set(kind, tmp_path):
    """ecos 0.7.2 reads parameter sets per component: our system-level binding is not applied (recorded)."""
    ecos = _ecos_binaries(tmp_path)
    ssp = make_archive(tmp_path / "comanip.ssp", fmus_of(kind, 2))
    work = tmp_path / "ecos_run"
    work.mkdir()
    out = work / "comanip.csv"
    cmd = [ecos, "simulate", "--path", ssp, "--stopTime", repr(10 * H), "--stepSize", repr(H), "--noParallel",
           "--parameterSet", "paper", "-l", "debug"]
    run = run_host(cmd, [out], lambda: out.exists() and len(out.read_text().splitlines()) == 12, cwd=work,
                   env=clean_env(), timeout=120)
    assert run.returncode == 0, (run.stdout + run.stderr)[-3000:]
    text = run.stdout + run.stderr
    assert "Parameterset 'paper' applied to 0 instances" in text, text[-3000:]
    # harmless for this system: paper.ssv holds the FMUs' defaults (tests/test_hosts_libcosim.py checks that)
    columns, data = _read_ecos_csv(out)
    assert data[0, columns["Plant.m_load"]] == pytest.approx(50.0)


def test_native_host_passing_an_unencoded_path_under_an_odd_folder_name(host, fmus, recorded, tmp_path):
    """Hosts such as fmusim and ecos pass ``file://`` + the path as it is, not percent-encoded (issue 23, defect 5):
    a name whose ``%41`` decodes to another folder and whose ``#`` would end a URI's path falls back to the path
    as given, and its ``%20`` (which pythonfmu's wrapper would make a space) goes through /proc/self/fd."""
    folder = tmp_path / "dir é #%41 %20 \u202e\u05d0"
    with zipfile.ZipFile(fmus["ComanipController"]) as z:
        z.extractall(folder)
    md = read_model_description(str(fmus["ComanipController"]))
    steps = 200
    out = tmp_path / "odd.csv"
    run, got = _run_native(host, folder, md, _short_inputs(recorded, tmp_path, steps), out, clean_env(), steps=steps)
    assert run.returncode == 0, run.stderr[-2000:]
    assert np.array_equal(got[:, 1:], recorded[2][:steps])
