"""The controller in any host: the host's delay, full-length runs, its step rule, and faults that are errors.

A Jacobi-like host (libcosim, ecos, Simulink's FMU block, OMSimulator) applies the
controller's output one step later than our Gauss-Seidel master; the controller is
told that delay by its parameter ``delay_steps`` (default 1), which comanip's master
sets to its own scheme's delay (docs/design.md, "Host delay").  The hosts other than
ours are in tests/test_hosts_*.py.
"""

import json
import subprocess
import sys

import numpy as np
import pytest
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.cosim.closed_loop import OUTPUTS, simulate_closed_loop
from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions, SimulationError
from comanip.orchestrator.cosim.metrics import per_cycle_amplification
from comanip.orchestrator.cosim.results import Result
from comanip.orchestrator.system.ssd import read_ssd

COMANIP = [sys.executable, "-m", "comanip"]
CONSTANT = {"Plant.m_delta": 0.0}


@pytest.fixture(scope="module")
def system(fmus):
    return read_ssd(SSP_DIR / "comanip.ssd")


def _median_amplification(result):
    return [float(np.median(per_cycle_amplification(result, 0.01, 0.005, axis)[1])) for axis in "xy"]


# ----------------------------------------------------------------------------- the master tells the delay


def test_the_master_tells_the_controller_its_schemes_delay(system):
    for scheme, delay in (("gauss-seidel", 0), ("jacobi", 1)):
        with CoSimulation(system, MasterOptions(stop_time=0.001, scheme=scheme)) as sim:
            assert sim.applied_delays == {"Controller.delay_steps": delay}
    # Gauss-Seidel with the plant stepped before the controller: its torque is applied a step late
    late = read_ssd(SSP_DIR / "comanip.ssd")
    late.order = ["Plant", "Human", "Controller"]
    with CoSimulation(late, MasterOptions(stop_time=0.001)) as sim:
        assert sim.applied_delays == {"Controller.delay_steps": 1}
    # the user's value wins, and nothing is told then
    with CoSimulation(system, MasterOptions(stop_time=0.001, parameters={"Controller.delay_steps": 2})) as sim:
        assert sim.applied_delays == {}


def test_jacobi_master_equals_the_jacobi_closed_loop_with_the_fmus_default(system):
    with CoSimulation(system, MasterOptions(stop_time=0.5, scheme="jacobi")) as sim:
        r = sim.run()
    c = simulate_closed_loop(stop_time=0.5, scheme="jacobi")  # delay_steps 1
    for name in c.names:
        assert np.abs(r[name] - c[name]).max() < 1e-9, name


# ----------------------------------------------------------------------------- stability over the loads


@pytest.mark.parametrize("mass", [10.0, 12.0, 13.0, 20.0, 50.0])
def test_jacobi_is_stable_and_amplifies_three_times_at_every_load(mass):
    # The paper's controller (delay_steps 0) diverges here below 12.07 kg; told the delay, it does not.
    r = simulate_closed_loop({**CONSTANT, "Plant.m_final": mass}, stop_time=2.0, scheme="jacobi")
    assert r.info["steps"] == 20000 and np.isfinite(r.data).all()
    assert _median_amplification(r) == pytest.approx([3.0, 3.0], abs=0.05)
    assert np.abs(r["Human.F_H_x"]).max() < 100.0 and np.abs(r["Human.F_H_y"]).max() < 100.0  # never saturated


def test_the_papers_controller_diverges_in_a_jacobi_host_as_an_error_naming_time_and_quantity(system):
    params = {**CONSTANT, "Plant.m_final": 10.0, "Controller.delay_steps": 0}
    with CoSimulation(system, MasterOptions(stop_time=1.0, scheme="jacobi", parameters=params)) as sim:
        with pytest.raises(SimulationError) as info:
            sim.run()
    text = str(info.value)
    assert "Controller: fmi2DoStep at t = " in text and "is beyond the bound 1000 N = 10 F_H_max" in text, text
    assert "estimate F_hat_" in text and "(estimator diverged)" in text
    partial = info.value.result
    assert 0.01 < partial.time[-1] < 0.1  # caught within a few cycles (measured: 33 ms)


def _run(tmp_path, *args):
    out = subprocess.run([*COMANIP, "run", "--mode", "es", "--no-plots", "--out", str(tmp_path), *args],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads((tmp_path / "metrics.json").read_text())["es"], Result.from_csv(tmp_path / "es.csv")


@pytest.mark.slow
@pytest.mark.parametrize("args", [[], ["--scheme", "jacobi"], ["--set", "Controller.delay_steps=1"]],
                         ids=["gauss-seidel", "jacobi", "gauss-seidel-fmu-default"])
def test_paper_scenario_runs_ten_seconds_in_every_scheme(fmus, tmp_path, args):
    """The FMUs' defaults, no SSV: the paper's 10 s in each scheme (the last: the FMU's default delay_steps = 1
    in a Gauss-Seidel host, i.e. told one step more than the host adds)."""
    m, es = _run(tmp_path, *args)
    assert m["steps"] == 100000 and es.time[-1] == pytest.approx(10.0)
    assert m["amplification_commanded"] == pytest.approx([3.0, 3.0], abs=0.05)
    assert _median_amplification(es) == pytest.approx([3.0, 3.0], abs=0.05)
    assert m["saturated_fraction"] == 0.0 and max(m["peak_F_H"]) < 60.0
    assert m["final_error_m"] < 1e-3
    assert np.isfinite(es.data).all()


# ----------------------------------------------------------------------------- the step rule, alone in fmpy


@pytest.mark.parametrize("name", ["ComanipPlant", "ComanipHuman", "ComanipController"])
def test_each_fmu_runs_alone_with_its_defaults_in_fmpy_simulate(fmus, tmp_path, name):
    # fmpy picks 1.6 ms communication steps here (its 1000-point cap on 1e-4 s): 16 controller steps each
    out = tmp_path / f"{name}.csv"
    proc = subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(fmus[name]), "--stop-time", "1",
                           "--output-file", str(out)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    from fmpy.util import read_csv

    res = read_csv(str(out))
    assert res["time"][-1] == pytest.approx(1.0)
    assert all(np.isfinite(res[n]).all() for n in res.dtype.names)
    if name == "ComanipHuman":  # the operator pulls the load from where it starts (0.2196, 0.8196) m
        assert res["x_d"][-1] == pytest.approx(0.2196 + 0.2, abs=1e-4)


@pytest.mark.slow
def test_controller_alone_runs_ten_seconds_in_simulate_fmu_driven_by_a_run(fmus, system):
    """fmpy.simulate_fmu passes t_{k+1} - t_k as the step (not exactly h after t ~ 0.5 s): all 100,000 steps run."""
    from fmpy import simulate_fmu

    with CoSimulation(system, MasterOptions(stop_time=10.0)) as sim:
        run = sim.run()
    n = 100000
    signals = np.zeros(n, dtype=[("time", float)] + [(q, float) for q in ("q1", "q2", "dq1", "dq2")])
    signals["time"] = np.arange(n) * 1e-4
    for q in ("q1", "q2", "dq1", "dq2"):
        signals[q] = run[f"Plant.{q}"][:n]
    outs = list(OUTPUTS["Controller"])
    res = simulate_fmu(str(fmus["ComanipController"]), stop_time=(n - 1) * 1e-4, output_interval=1e-4,
                       input=signals, output=outs, start_values={"delay_steps": 0})
    assert len(res) == n and res["time"][-1] == pytest.approx(9.9999)
    # fmpy records the outputs after each step: its row k + 1 is the run's row k (computed at t_k)
    for name in outs:
        got, want = res[name][1:], run[f"Controller.{name}"][:n - 1]
        assert np.abs(got - want).max() <= 1e-6 * max(1.0, np.abs(want).max()), name


def _driven(fmus, name, **kw):
    from tests.fmu_driver import Driven

    return Driven(fmus[name], f"{name}_step_rule", **kw)


@pytest.mark.parametrize("name", ["ComanipPlant", "ComanipHuman", "ComanipController"])
def test_time_must_run_on_and_fixed_steps_are_whole_multiples(fmus, name):
    from fmpy.fmi1 import FMICallException

    d = _driven(fmus, name)
    try:
        d.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-4)
        # rounding of t_k = k h and of the step: accepted
        d.fmu.doStep(currentCommunicationPoint=1e-4 * (1 + 1e-12), communicationStepSize=1e-4 * (1 - 1e-12))
        refused = [(3e-4, 1e-4), (1e-4, 1e-4), (2e-4, -1e-4), (2e-4, float("nan"))]  # a jump, back, bad steps
        if name == "ComanipController":
            refused.append((2e-4, 1.5e-4))  # not a whole multiple of its fixed h
        for t, step in refused:
            d.messages.clear()
            with pytest.raises(FMICallException, match="status 3"):
                d.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            errors = [m for _, s, m, _ in d.messages if s == 3]
            assert len(errors) == 1 and (f"t = {t!r} s" in errors[0] or f"{step!r} s" in errors[0]), errors
        d.fmu.doStep(currentCommunicationPoint=2e-4, communicationStepSize=3e-4)  # 3 h, then on from 5 h
        d.fmu.doStep(currentCommunicationPoint=5e-4, communicationStepSize=1e-4)
    finally:
        d.close()


def test_a_failed_step_leaves_the_fmu_failed_with_nan_outputs(fmus):
    """So a host that ignores fmi2Error (ecos 0.7.2) records NaN, not plausible numbers, from the failure on."""
    from fmpy.fmi1 import FMICallException

    d = _driven(fmus, "ComanipController", parameters={"F_H_max": 0.001})  # bounds 0.01 N: the first force fails
    try:
        with pytest.raises(FMICallException):
            d.run({"q1": np.full(3, 0.5236), "q2": np.full(3, 2.0944), "dq1": [0.0, 0.01, 0.02],
                   "dq2": [0.0, -0.01, -0.02]}, ["F_hat_x"])
        assert np.isnan(d.get(["tau1", "tau2", "F_hat_x", "F_R_y", "phase"])).all()
        d.messages.clear()
        with pytest.raises(FMICallException):
            d.fmu.doStep(currentCommunicationPoint=2e-4, communicationStepSize=1e-4)
        assert any("failed earlier and cannot go on" in m for _, s, m, _ in d.messages if s == 3), d.messages
    finally:
        d.close()
