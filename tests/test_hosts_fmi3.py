"""The controller FMU in a native host: fmusim (the Modelica Association's reference host), 10 s alone.

fmusim has no Python: comanip's FMI 3.0 shim (fmus/native/fmi3_shim.c) loads libpython for pythonfmu3's
wrapper, in a clean environment.  The controller is fed the plant outputs of the paper scenario's
closed loop (Jacobi, as fmusim steps: the FMU's default delay_steps = 1) from an input file; its outputs
must be the closed loop's controller outputs, every step for 10 s, to the 16 digits fmusim writes.
Both kinds of FMU (tests/native/kinds.py: the pythonfmu FMUs and their native C twins), FMI 3.0; the native
FMU in FMI 2.0 too.
"""

import zipfile

import numpy as np
import pytest
from comanip.orchestrator.cosim.closed_loop import OUTPUTS, simulate_closed_loop

from tests.native.fmusim_support import fmusim
from tests.native.hostrun import clean_env, run_host
from tests.native.kinds import fmus_of

H = 1e-4
STOP = 10.0
STEPS = 100_000
INPUTS = ("q1", "q2", "dq1", "dq2")
CTRL_OUTPUTS = OUTPUTS["Controller"]


@pytest.fixture(scope="module")
def fmusim_exe(request):
    """fmusim (tests/native/fmusim_support.py), or a skip naming what to provide, before anything is computed."""
    return fmusim(request.config.cache)


@pytest.fixture(scope="module")
def closed_loop(tmp_path_factory):
    """The core closed loop for 10 s (Jacobi) and fmusim's input file: the plant outputs at every t_k = k h.

    A Jacobi row k holds what the controller sampled at t_k (the plant's outputs at t_k) and the controller
    outputs of the step before: fmusim's row k (its outputs after the step that ends at t_k) is the same row.
    """
    core = simulate_closed_loop(stop_time=STOP, scheme="jacobi")
    path = tmp_path_factory.mktemp("fmusim_inputs") / "inputs.csv"
    rows = ["time," + ",".join(INPUTS)]
    for k in range(STEPS + 1):
        rows.append(",".join([repr(k * H)] + [repr(float(core[f"Plant.{n}"][k])) for n in INPUTS]))
    path.write_text("\n".join(rows) + "\n")
    return core, path


# fmusim spends ~30 s of a run reading the 100,001-row input file: FMI 2.0 for the native FMU only (the pythonfmu
# FMI 2.0 controller's run in a C host is tests/test_hosts_native.py's)
@pytest.mark.slow  # the whole 10 s in another host, three times
@pytest.mark.parametrize("kind, fmi", [("pythonfmu", 3), ("native", 3), ("native", 2)])
def test_controller_alone_10_s_in_fmusim(fmusim_exe, kind, fmi, closed_loop, tmp_path):
    exe = fmusim_exe
    controller = fmus_of(kind, fmi)["ComanipController"]
    core, inputs = closed_loop
    out = tmp_path / "fmusim.csv"
    log = tmp_path / "fmusim.log"
    # fmusim ends a run where the time is "close" to the stop time, within 1e-5 relative (FMIIsClose): at
    # 9.9999 s for --stop-time 10 with h = 0.1 ms.  One h more makes it take the step to 10 s and stop there.
    cmd = [exe, "--interface-type", "cs", "--stop-time", repr(STOP + H), "--output-interval", repr(H),
           "--input-file", inputs, "--output-file", out, "--log-file", log, "--log-level", "warning",
           controller]

    def complete():
        return out.exists() and len(out.read_text().splitlines()) == STEPS + 2  # header, t = 0 .. 10 s

    run = run_host(cmd, [out], complete, env=clean_env(), timeout=600)
    text = log.read_text() if log.exists() else ""
    assert run.returncode == 0, (run.stdout + run.stderr + text)[-3000:]
    assert complete(), (run.stdout + run.stderr + text)[-3000:]
    got = np.genfromtxt(out, delimiter=",", names=True)
    assert np.array_equal(got["time"], np.array([float(f"{k * H:.16g}") for k in range(STEPS + 1)]))
    for name in CTRL_OUTPUTS:
        want = np.array([float(f"{v:.16g}") for v in core[f"Controller.{name}"][:STEPS + 1]])
        assert np.array_equal(got[name], want), (name, np.abs(got[name] - want).max())
    assert np.ptp(got["tau1"]) > 1.0 and set(got["phase"]) == {0.0, 1.0}  # the controller worked: torques, cycles


def test_fmi3_shim_does_not_link_python(tmp_path):
    """The shim dlopens libpython at run time and names no Python symbol (fmusim has no Python to resolve it)."""
    import subprocess

    with zipfile.ZipFile(fmus_of("pythonfmu", 3)["ComanipController"]) as z:
        z.extract("binaries/x86_64-linux/ComanipController.so", tmp_path)
    shim = tmp_path / "binaries" / "x86_64-linux" / "ComanipController.so"
    needed = subprocess.run(["readelf", "-d", str(shim)], capture_output=True, text=True, check=True).stdout
    assert "python" not in needed
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(shim)], capture_output=True, text=True,
                               check=True).stdout.split()
    assert undefined and not [s for s in undefined if s.startswith(("Py", "_Py"))], undefined
