"""The native FMUs (docs/native-twins.md) where the pythonfmu FMUs cannot go, and in the checkers (issue 30, item 4).

* The FMU Compliance Checker (fmuCheck.linux64, built from <shared>/vendor): every FMI 2.0 FMU of both kinds,
  its simulation at the DefaultExperiment's step: no error, and every warning one that
  docs/importing-the-controller-fmu.md explains (its section 9, "Native FMUs: what was run where", quotes it).
* fmpy: a bare Jacobi loop over the three native FMUs for the paper's 10 s equals our master's run of the
  pythonfmu FMUs bit for bit.
* Other platforms, run: tests/native/fmi2_system_host.c (a Jacobi loop in C) cross-compiled with Zig runs the
  paper scenario's 10 s over the FMUs' aarch64-linux binaries under qemu-aarch64 (Debian's aarch64 glibc) and
  over their x86_64-windows DLLs under wine64; x86_64 Linux (the same host, built by Zig too) is the yardstick.
  aarch64 glibc gives the same bits; Windows' C runtime (wine's) rounds sin/cos/exp differently in the last
  bit for some arguments (measured by a probe of the C library alone), which the closed loop carries to
  ~1e-14 m: the difference is measured, printed and bounded.
* Darwin binaries: checked only (no macOS here): Mach-O 64-bit x86_64 and arm64, exporting every fmi2*/fmi3*
  function of co-simulation.
"""

import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.native.fmucheck_support import check, fmucheck
from tests.native.hosts_common import STEPS, H, fmpy_jacobi
from tests.native.kinds import KINDS, MODELS, fmus_of
from tests.native.platforms import TARGETS, SystemHost, binaries, macho_exports, zig_cc

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "importing-the-controller-fmu.md"
SECTION = "9. Native FMUs: what was run where"

FMI2_CS_FUNCTIONS = (
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
)
FMI3_CS_FUNCTIONS = (
    "fmi3GetVersion", "fmi3SetDebugLogging", "fmi3InstantiateCoSimulation", "fmi3FreeInstance",
    "fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3EnterEventMode", "fmi3Terminate", "fmi3Reset",
    "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3SetInt32", "fmi3GetFMUState", "fmi3SetFMUState",
    "fmi3FreeFMUState", "fmi3EnterStepMode", "fmi3GetOutputDerivatives", "fmi3DoStep",
)


def _doc_section():
    text = DOC.read_text()
    start = text.index(f"## {SECTION}")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else len(text)]


# ------------------------------------------------------------------ the FMU Compliance Checker


@pytest.fixture(scope="module")
def fmucheck_exe(request):
    return fmucheck(request.config.cache)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("kind", KINDS)
def test_fmucheck_finds_no_error_and_no_unexplained_warning(fmucheck_exe, kind, model, tmp_path):
    """The XML check and the co-simulation run over the DefaultExperiment (0 .. 10 s at its stepSize 1e-4 s), the
    inputs at their start values."""
    from fmpy import read_model_description

    fmu = fmus_of(kind, 2)[model]
    experiment = read_model_description(str(fmu)).defaultExperiment
    # every step of h run, one output row per 100 of them (-n 0, a row per step, costs 6x as long: the CSV)
    run = check(fmucheck_exe, fmu, tmp_path, "-h", experiment.stepSize, "-s", experiment.stopTime, "-n", "1000")
    assert run.returncode == 0, run.log[-3000:]
    assert run.errors == 0 and run.lines("ERROR") == [] and run.lines("FATAL") == [], run.log[-3000:]
    section = _doc_section()
    unexplained = sorted({line.split("] ", 1)[1] for line in run.lines("WARNING")
                          if line.split("] ", 1)[1] not in section})
    assert unexplained == [], f"warnings not explained in {DOC.name}'s section '{SECTION}': {unexplained}"
    assert run.fmu_messages == 0, run.log[-3000:]  # the FMU itself logged no warning or error
    rows = np.genfromtxt(run.output, delimiter=",", names=True)
    assert len(rows) >= 1001 and rows["time"][-1] >= float(experiment.stopTime) - float(experiment.stepSize)
    assert np.isfinite(np.array(rows.tolist())).all()
    print(f"fmuCheck, {kind} {model}: {run.errors} errors, {run.warnings} warnings (explained), "
          f"{run.fmu_messages} FMU messages")


# ------------------------------------------------------------------ fmpy


@pytest.mark.slow
def test_native_fmus_in_a_bare_fmpy_jacobi_loop_equal_our_master_bit_for_bit(host_runs, tmp_path):
    """The paper's 10 s; the master ran the pythonfmu FMUs with paper.ssv, the loop sets no parameter (the FMUs'
    defaults are paper.ssv's values)."""
    reference = host_runs.reference()
    got = fmpy_jacobi(fmus_of("native", 2), STEPS, lambda k: (k * H, H), tmp_path)
    assert got.names == reference.names
    for name in reference.names:
        assert np.array_equal(got[name], reference[name]), (name, np.abs(got[name] - reference[name]).max())


# ------------------------------------------------------------------ other platforms, run


@pytest.fixture(scope="session")
def system_hosts(tmp_path_factory, request):
    """{zig target: SystemHost built for it}; wine's prefix kept in the pytest cache (made once: ~10 s)."""
    zig_cc()
    folder = tmp_path_factory.mktemp("system-hosts")
    wineprefix = Path(request.config.cache.mkdir("wineprefix")) / "prefix"
    return {target: SystemHost(target, folder / target, wineprefix).build() for target in TARGETS}


@pytest.fixture(scope="session")
def on_x86_64_linux(system_hosts, tmp_path_factory, host_runs):
    """The yardstick: the same C host and loop on x86_64 Linux, the FMUs' x86_64-linux binaries."""
    return host_runs.get(("system-host", "x86_64-linux"), lambda: system_hosts["x86_64-linux-gnu.2.17"].run(
        fmus_of("native", 2), tmp_path_factory.mktemp("x86_64-linux"), STEPS, H))


@pytest.mark.slow
def test_the_c_host_on_x86_64_linux_equals_our_master_bit_for_bit(on_x86_64_linux, host_runs):
    names, rows = on_x86_64_linux
    reference = host_runs.reference()
    assert names == reference.names
    assert np.array_equal(rows, reference.data), np.abs(rows - reference.data).max()


def _compare(names, rows, yardstick):
    """{'values': differing values, 'dx': .., 'dy': .., 'worst': worst difference of a signal's scale}."""
    diff = np.abs(rows - yardstick)
    scale = np.maximum(1.0, np.abs(yardstick).max(axis=0))
    return {"values": int((rows != yardstick).sum()), "of": int(rows.size),
            "dx": float(diff[:, names.index("Plant.x")].max()), "dy": float(diff[:, names.index("Plant.y")].max()),
            "worst": float((diff / scale).max())}


@pytest.mark.slow
def test_the_aarch64_linux_binaries_under_qemu_equal_x86_64_bit_for_bit(system_hosts, on_x86_64_linux, tmp_path):
    names, yardstick = on_x86_64_linux
    got_names, rows = system_hosts["aarch64-linux-gnu.2.17"].run(fmus_of("native", 2), tmp_path, STEPS, H)
    assert got_names == names
    found = _compare(names, rows, yardstick)
    print(f"aarch64-linux (qemu-aarch64, Debian's aarch64 glibc) vs x86_64-linux: {found}")
    assert found["values"] == 0, found


@pytest.mark.slow
def test_the_windows_dlls_under_wine_agree_with_x86_64_to_the_last_bits_of_libm(system_hosts, on_x86_64_linux,
                                                                                  tmp_path):
    """Bit for bit where Windows' C runtime computes sin, cos and exp as glibc does; measured and bounded where it
    does not (tests/native/libm_probe.c shows the C runtime alone differing)."""
    names, yardstick = on_x86_64_linux
    got_names, rows = system_hosts["x86_64-windows-gnu"].run(fmus_of("native", 2), tmp_path, STEPS, H)
    assert got_names == names
    found = _compare(names, rows, yardstick)
    print(f"x86_64-windows (wine64) vs x86_64-linux: {found}")
    assert np.array_equal(rows[:, 0], yardstick[:, 0])  # the same time points
    assert found["dx"] < 1e-12 and found["dy"] < 1e-12, found
    # the controller differentiates velocities (divides by h): last-bit differences grow 1e4-fold there
    assert found["worst"] < 1e-9, found
    names_phase = names.index("Controller.phase")
    assert np.array_equal(rows[:, names_phase], yardstick[:, names_phase])


def test_windows_c_runtime_rounds_libm_differently_from_glibc(system_hosts, tmp_path):
    """What explains the Windows difference: sin, cos, exp of 20,000 arguments in the ranges the models use,
    computed by a C program under wine (the C runtime the DLLs call) against CPython's math (glibc), which
    the x86_64-linux binaries and the pythonfmu FMUs call."""
    host = system_hosts["x86_64-windows-gnu"]
    exe = tmp_path / "libm_probe.exe"
    probe = Path(__file__).parent / "native" / "libm_probe.c"
    build = subprocess.run([*zig_cc(), "-target", host.target, "-std=c99", "-O2", "-ffp-contract=off", "-o",
                            str(exe), str(probe)], capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr[-3000:]
    out = tmp_path / "probe.f64"
    prefix, env = host.command()
    run = subprocess.run([*map(str, prefix[:-1]), str(exe), host.path(out)], capture_output=True, text=True,
                         env=env, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    n = 20_000
    got = np.fromfile(out, dtype="<f8").reshape(n, 4)
    x = got[:, 0]
    assert np.array_equal(x, np.array([-4.0 + 8.0 * i / n for i in range(n)]))
    counts = {}
    for column, f in ((1, math.sin), (2, math.cos), (3, math.exp)):
        want = np.array([f(v) for v in x])
        ulps = np.abs(got[:, column] - want) / np.spacing(np.abs(want))
        counts[f.__name__] = int((got[:, column] != want).sum())
        assert ulps.max() <= 1.0, (f.__name__, ulps.max())  # both within an ulp: different roundings, not bugs
    print(f"Windows C runtime (wine) vs glibc, of {n} arguments in [-4, 4): differing results {counts}")


# ------------------------------------------------------------------ Darwin, checked only


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", MODELS)
def test_darwin_binaries_are_macho_dylibs_exporting_the_fmi_functions(model, fmi):
    """Not run (no macOS here): the format (64-bit Mach-O, x86_64 and arm64) and the exported symbols."""
    found = binaries(fmus_of("native", fmi)[model])
    wanted = FMI2_CS_FUNCTIONS if fmi == 2 else FMI3_CS_FUNCTIONS
    for cpu in ("x86_64", "aarch64"):
        assert ("Mach-O", cpu) in found, (model, fmi, sorted(found))
        name, data = found[("Mach-O", cpu)]
        assert re.fullmatch(rf"binaries/[^/]+/{model}\.dylib", name), name
        exported = set(macho_exports(data))
        assert [f for f in wanted if f not in exported] == [], (model, cpu)
