"""The controller FMU in a native host: fmusim (the Modelica Association's reference host), alone (10 s once).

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
    folder = tmp_path_factory.mktemp("fmusim_inputs")

    def inputs(steps):
        """The input file of a run of ``steps`` steps: its rows only (fmusim's cost grows with the rows it holds)."""
        path = folder / f"inputs-{steps}.csv"
        rows = ["time," + ",".join(INPUTS)]
        for k in range(steps + 1):
            rows.append(",".join([repr(k * H)] + [repr(float(core[f"Plant.{n}"][k])) for n in INPUTS]))
        path.write_text("\n".join(rows) + "\n")
        return path

    return core, inputs


# fmusim looks its input up from the table's start at every step: a run of n steps costs ~n^2 (70 s of fmusim's
# own time for the 100,000 steps of 10 s, even with the native FMU, whose stepping takes 0.2 s).  The full 10 s
# runs once, the native FMI 3.0 controller; the pythonfmu FMI 3.0 and the native FMI 2.0 controllers 1 s here,
# their full 10 s in other independent hosts (OMSimulator's FMI 3.0 CLI: tests/test_hosts_omsimulator_fmi3.py;
# libcosim, ecos and OMSimulator: tests/test_hosts_libcosim.py, test_hosts_native.py, test_hosts_omsimulator.py).
# FMI 2.0 for the native FMU only (the pythonfmu FMI 2.0 controller's run in a C host is test_hosts_native.py's).
@pytest.mark.slow  # the whole 10 s in another host
@pytest.mark.parametrize("kind, fmi, stop", [("pythonfmu", 3, 1.0), ("native", 3, STOP), ("native", 2, 1.0)])
def test_controller_alone_in_fmusim(fmusim_exe, kind, fmi, stop, closed_loop, tmp_path):
    exe = fmusim_exe
    controller = fmus_of(kind, fmi)["ComanipController"]
    core, inputs_for = closed_loop
    out = tmp_path / "fmusim.csv"
    log = tmp_path / "fmusim.log"
    steps = round(stop / H)
    # fmusim ends a run where the time is "close" to the stop time, within 1e-5 relative (FMIIsClose): at
    # 9.9999 s for --stop-time 10 with h = 0.1 ms (|10 - 9.9999| <= 1e-5 x 10).  One h more makes it take the
    # step to 10 s and stop there.  At 1 s the tolerance (1e-5 s) is below h: it stops at 1 s itself.
    stop_arg = stop + H if stop * 1e-5 >= H else stop
    cmd = [exe, "--interface-type", "cs", "--stop-time", repr(stop_arg), "--output-interval", repr(H),
           "--input-file", inputs_for(steps), "--output-file", out, "--log-file", log, "--log-level", "warning",
           controller]

    def complete():
        return out.exists() and len(out.read_text().splitlines()) == steps + 2  # header, t = 0 .. stop

    run = run_host(cmd, [out], complete, env=clean_env(), timeout=600)
    text = log.read_text() if log.exists() else ""
    assert run.returncode == 0, (run.stdout + run.stderr + text)[-3000:]
    assert complete(), (run.stdout + run.stderr + text)[-3000:]
    got = np.genfromtxt(out, delimiter=",", names=True)
    assert np.array_equal(got["time"], np.array([float(f"{k * H:.16g}") for k in range(steps + 1)]))
    for name in CTRL_OUTPUTS:
        want = np.array([float(f"{v:.16g}") for v in core[f"Controller.{name}"][:steps + 1]])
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
