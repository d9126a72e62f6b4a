"""The compiled stepping loop (orchestrator/cosim/c/stepping_loop.c) is the Python loop, bit for bit (issue 35).

Every comparison runs the same system twice through the master, ``loop="python"`` (engine.py's generated loop)
and ``loop="compiled"``, over the native FMUs (FMI 2.0 and 3.0): every recorded value of every row the same
double, a run that fails failing at the same step with the same message, a signal ending ``comanip run`` with
the same status and message.  The 20 drawn scenarios are test_native_equal.py's (its generator).
"""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from comanip.orchestrator.errors import SimulationError, UserError

from tests.test_cli_run import OnATerminal, strict_json
from tests.test_native_equal import SCENARIOS, _drawn_scenario, _lightest_load_radius

COMANIP = [sys.executable, "-m", "comanip"]


@pytest.fixture(scope="module")
def compiled():
    """The compiled loop's library (built into the FMU cache on first use), or skip naming what is missing."""
    from comanip.orchestrator.cosim.loop_build import library

    from tests.optional import unavailable

    lib, why = library()
    if lib is None:
        unavailable(f"the compiled loop cannot be built: {why} (install gcc, or pip install ziglang)")
    return lib


@pytest.fixture(scope="module")
def native_fmus():
    from comanip.orchestrator.native_build import native_fmu_paths

    return {2: native_fmu_paths(2), 3: native_fmu_paths(3)}


def _native_system(fmi):
    """The paper scenario's system on the native twins of FMI ``fmi`` (resources/native[/fmi3]/<Model>.fmu)."""
    from comanip.orchestrator.scenario.system import DEFAULT_SSD
    from comanip.orchestrator.system.ssd import read_ssd

    system = read_ssd(DEFAULT_SSD)
    for comp in system.components.values():
        comp.source = str(Path("resources/native") / ("fmi3" if fmi == 3 else "") / Path(comp.source).name)
    return system


def _master_run(fmi, loop, **options):
    """(the loop that ran, Result or the SimulationError's (message, kind, call, time, partial Result))."""
    from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions

    with CoSimulation(_native_system(fmi), MasterOptions(loop=loop, **options)) as sim:
        ran = sim.loop
        try:
            return ran, sim.run()
        except SimulationError as exc:
            return ran, (str(exc), exc.kind, exc.call, exc.time, exc.result)


def _same_bits(a, b, label):
    assert a.names == b.names, label
    assert a.data.shape == b.data.shape, f"{label}: {a.data.shape} rows vs {b.data.shape}"
    same = a.data.view(np.uint64) == b.data.view(np.uint64)  # the same bits (NaN included)
    if not same.all():
        row, col = np.argwhere(~same)[0]
        raise AssertionError(f"{label}: first difference at t = {a.data[row, 0]!r} s in {a.names[col]}: "
                             f"{a.data[row, col]!r} (python) vs {b.data[row, col]!r} (compiled)")


def _compare(fmi, label, **options):
    (ran_p, python), (ran_c, comp) = _master_run(fmi, "python", **options), _master_run(fmi, "compiled", **options)
    assert (ran_p, ran_c) == ("python", "compiled"), label
    if isinstance(python, tuple) or isinstance(comp, tuple):
        assert isinstance(python, tuple) and isinstance(comp, tuple), f"{label}: one failed: {python} / {comp}"
        assert python[:4] == comp[:4], label
        _same_bits(python[4], comp[4], f"{label}, the partial result")
        return python
    _same_bits(python, comp, label)
    for key in ("steps", "complete", "scheme"):
        assert python.info[key] == comp.info[key], key
    return python


@pytest.mark.parametrize("fmi", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("mode", ["es", "baseline"])
def test_the_paper_scenario_is_bit_for_bit_the_python_loop(compiled, native_fmus, fmi, scheme, mode):
    from comanip.orchestrator.scenario.plan import MODES

    result = _compare(fmi, f"FMI {fmi}, {scheme}, {mode}", stop_time=0.5, scheme=scheme,
                      parameters={"Controller.mode": MODES[mode]})
    assert result.data.shape[0] == 5001 and result.info["complete"]


@pytest.mark.parametrize("fmi", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("every", [7, 1000])
def test_output_every_records_the_same_rows(compiled, native_fmus, fmi, every):
    result = _compare(fmi, f"FMI {fmi}, every {every}", stop_time=0.2, output_interval=every, scheme="jacobi")
    assert result.data.shape[0] == (2000 - 1) // every + 2  # the recorded steps and the last row


def test_the_full_10_s_in_both_modes_through_simulate(compiled, native_fmus):
    import comanip

    python = comanip.simulate(native=True, mode="both", loop="python")
    comp = comanip.simulate(native=True, mode="both", loop="compiled")
    for mode in ("es", "baseline"):
        assert python.results[mode].data.shape[0] == 100_001
        assert (python.results[mode].info["loop"], comp.results[mode].info["loop"]) == ("python", "compiled")
        _same_bits(python.results[mode], comp.results[mode], f"paper scenario 10 s, {mode}")
        assert python.metrics[mode].keys() == comp.metrics[mode].keys()


@pytest.mark.slow
@pytest.mark.parametrize("index", range(SCENARIOS))
def test_twenty_drawn_scenarios_are_bit_for_bit_the_python_loop(compiled, native_fmus, index):
    rng = np.random.default_rng(20261224 + index)  # test_native_equal's scenarios, drawn by its generator
    params = _drawn_scenario(rng)
    scheme = "jacobi" if index % 2 else "gauss-seidel"
    mode = "baseline" if index % 5 == 4 else "es"
    stable = _lightest_load_radius(params, scheme) < 1.0
    stop = 10.0 if stable else 1.0
    import comanip

    def run(loop):
        try:
            out = comanip.simulate(native=True, mode=mode, scheme=scheme, stop_time=stop, parameters=params,
                                   loop=loop)
        except (SimulationError, UserError) as exc:
            return ("error", type(exc).__name__, str(exc), getattr(exc, "result", None))
        return out.results[mode]

    python, comp = run("python"), run("compiled")
    label = f"scenario {index} ({scheme}, {mode}, {stop} s)"
    if isinstance(python, tuple) or isinstance(comp, tuple):
        assert isinstance(python, tuple) and isinstance(comp, tuple) and python[:3] == comp[:3], label
        if python[3] is not None:
            _same_bits(python[3], comp[3], label)
    else:
        assert comp.info["loop"] == "compiled"
        _same_bits(python, comp, label)


# Controller.Phi = 10^6: the controller's torque leaves its bound within 20 ms (its doStep: fmi2Error); Human.K and
# F_max = 10^300 in baseline: the plant's state diverges in its first step
DIVERGING = {"controller": ("es", {"Controller.Phi": 1e6}),
             "plant": ("baseline", {"Human.K": 1e300, "Human.F_max": 1e300})}


@pytest.mark.parametrize("fmi", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("which", sorted(DIVERGING))
def test_a_failing_do_step_is_reported_as_the_python_loop_reports_it(compiled, native_fmus, fmi, scheme, which):
    from comanip.orchestrator.scenario.plan import MODES

    mode, params = DIVERGING[which]
    failed = _compare(fmi, f"FMI {fmi}, {scheme}, {which} diverging", stop_time=1.0, scheme=scheme,
                      parameters={**params, "Controller.mode": MODES[mode]})
    message, kind, call, time, partial = failed
    assert (kind, call) == ("diverged", "fmi2DoStep") and f"{which.capitalize()}: fmi2DoStep at t = " in message
    assert 0 < time < 1.0 and len(partial) >= 1


def test_a_failing_run_exits_as_the_python_loop_does(compiled, native_fmus, tmp_path):
    mode, params = DIVERGING["plant"]
    seen = {}
    for loop in ("python", "compiled"):
        out = tmp_path / loop
        proc = _cli("run", "--native", "--loop", loop, "--mode", mode, "--stop-time", "0.1", "--no-plots",
                    *(f"--set={k}={v!r}" for k, v in params.items()), "--out", str(out))
        assert proc.returncode == 1, proc.stderr
        m = strict_json(out / "metrics.json")
        assert m["provenance"]["status"] == "failed" and m["provenance"]["loop"][mode]["loop"] == loop
        seen[loop] = (proc.stderr.replace(str(out), "OUT"), (out / f"{mode}.partial.csv").read_bytes())
    assert seen["python"] == seen["compiled"]
    assert "comanip run: error: baseline: Plant: fmi2DoStep at t = 0.0001 s failed: " in seen["compiled"][0]


def test_a_pythonfmu_fmu_among_them_runs_the_python_loop_and_says_why(compiled, native_fmus, fmus):
    import comanip

    out = comanip.simulate(native=["Controller"], mode="es", stop_time=0.01, loop="compiled")
    info = out.results["es"].info
    assert info["loop"] == "python" and "pythonfmu FMUs among them (Human, Plant)" in info["loop_reason"]


def test_real_time_pacing_reports_the_python_loops_fields(compiled, native_fmus):
    """Paced, each step starts at its deadline or later (never early); the figures are the Python pacing's."""
    runs = {loop: _master_run(2, loop, stop_time=0.05, real_time=True) for loop in ("python", "compiled")}
    (_, python), (ran, comp) = runs["python"], runs["compiled"]
    assert ran == "compiled"
    _same_bits(python, comp, "paced")
    assert python.info.keys() == comp.info.keys()
    assert comp.info["steps"] == 500 and comp.info["lateness_p50_s"] >= 0.0 and comp.info["lateness_max_s"] >= 0.0
    assert comp.info["wall_time_s"] >= 0.05  # a paced run ends at t_n's deadline, never ahead of the wall clock


def _cli(*args, env=None):
    return subprocess.run([*COMANIP, *args], capture_output=True, text=True, timeout=300, env=env)


def test_run_provenance_names_the_loop_and_loop_python_is_taken(compiled, native_fmus, tmp_path):
    for loop, why in ((None, "every FMU is native"), ("python", "asked for"), ("compiled", "asked for")):
        out = tmp_path / str(loop)
        args = ("run", "--native", "--mode", "es", "--stop-time", "0.01", "--no-plots", "--out", str(out))
        proc = _cli(*args, *(("--loop", loop) if loop else ()))
        assert proc.returncode == 0, proc.stderr
        provenance = strict_json(out / "metrics.json")["provenance"]
        assert provenance["loop"] == {"es": {"loop": loop or "compiled", "why": why}}


def test_without_a_compiler_the_python_loop_runs_said_once(native_fmus, tmp_path):
    env = dict(os.environ, CC=str(tmp_path / "no-such-cc"))
    out = tmp_path / "out"
    proc = _cli("run", "--native", "--mode", "both", "--stop-time", "0.01", "--no-plots", "--out", str(out), env=env)
    assert proc.returncode == 0, proc.stderr
    notes = [line for line in proc.stderr.splitlines() if "compiled loop is not available" in line]
    assert len(notes) == 1 and "no-such-cc" in notes[0] and notes[0].endswith("the Python loop runs"), proc.stderr
    loops = strict_json(out / "metrics.json")["provenance"]["loop"]
    assert {m: v["loop"] for m, v in loops.items()} == {"es": "python", "baseline": "python"}
    assert "not available here" in loops["es"]["why"]


def _masked(text):
    return re.sub(r"\d+(\.\d+)?(e[-+]?\d+)?", "N", text)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_run_ends_it_as_the_python_loop_does(compiled, native_fmus, tmp_path, signum):
    """Ctrl-C or SIGTERM while the compiled loop steps: exit status, message and partial result as the Python
    loop's (the step it stops at is the signal's moment, masked in the comparison)."""
    seen = {}
    for loop in ("python", "compiled"):
        out = tmp_path / loop
        run = OnATerminal("run", "--native", "--loop", loop, "--mode", "es", "--stop-time", "500", "--output-every",
                          "1000", "--no-plots", "--out", str(out))
        run.wait_for(r"es\s+\[#*\s*\]\s+\d+\.\d%")  # the progress bar: it is stepping
        run.proc.send_signal(signum)
        status, _, err = run.finish()
        lines = [line for line in err.splitlines() if line.startswith("comanip run: ")]
        assert status == 128 + signum and len(lines) == 1, err
        m = strict_json(out / "metrics.json")
        assert m["provenance"]["status"] == "interrupted" and m["provenance"]["loop"]["es"]["loop"] == loop
        assert (out / "es.partial.csv").exists() and not (out / "es.csv").exists()
        seen[loop] = _masked(lines[0].replace(str(out), "OUT"))
    assert seen["python"] == seen["compiled"]
    assert re.search(r"interrupted (by SIGTERM )?at t = ", seen["compiled"])


def test_sweep_spec_takes_a_loop_and_refuses_another(native_fmus, tmp_path):
    from comanip.orchestrator.sweep.spec import SpecError, load_spec

    spec = tmp_path / "s.toml"
    spec.write_text('loop = "compiled"\n[[axis]]\nname = "Controller.Phi"\nvalues = [1.0, 2.0]\n')
    assert load_spec(spec).loop == "compiled"
    from comanip.orchestrator.sweep.runner import SweepOptions, prepare

    for flag, loop in ((None, "compiled"), ("python", "python")):  # the flag over the spec
        plan = prepare(load_spec(spec), SweepOptions(table=tmp_path / "t.parquet", native=True, loop=flag))
        assert [t["loop"] for t in plan.tasks] == [loop, loop] and plan.meta["settings"]["loop"] == loop
    spec.write_text('loop = "fast"\n[[axis]]\nname = "Controller.Phi"\nvalues = [1.0, 2.0]\n')
    with pytest.raises(SpecError, match="loop = 'fast': allowed python, compiled"):
        load_spec(spec)



def test_simulate_refuses_another_loop_in_one_line():
    import comanip

    with pytest.raises(UserError, match=r"^loop='fast': 'python' or 'compiled'$"):
        comanip.simulate(loop="fast")
