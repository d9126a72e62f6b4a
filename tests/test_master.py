"""The fmpy master against the in-process closed loop, and the paper's numbers from the co-simulation."""

import numpy as np
import pytest
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions, SimulationError
from comanip.orchestrator.cosim.metrics import mode_metrics
from comanip.orchestrator.system.ssd import read_ssd


@pytest.fixture(scope="module")
def system(fmus):
    return read_ssd(SSP_DIR / "comanip.ssd")


def cosim(system, **kw):
    params = kw.pop("parameters", {})
    with CoSimulation(system, MasterOptions(parameters=params, **kw)) as sim:
        return sim.run()


@pytest.mark.parametrize("mode", [1, 0], ids=["es", "baseline"])
@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_cosimulation_matches_core_closed_loop_1s(system, mode, scheme):
    r = cosim(system, stop_time=1.0, scheme=scheme, parameters={"Controller.mode": mode})
    c = simulate_closed_loop(stop_time=1.0, scheme=scheme, mode=mode)
    assert r.names == c.names
    pos = np.hypot(r["Plant.x"] - c["Plant.x"], r["Plant.y"] - c["Plant.y"])
    assert pos.max() < 1e-9
    for name in c.names:
        assert np.abs(r[name] - c[name]).max() < 1e-9, name


def test_paper_scenario_amplification_and_estimate(system):
    """The move is over by ~1.4 s (|F_H| < 1 N after): 1.6 s hold every counted cycle."""
    r = cosim(system, stop_time=1.6)
    m = mode_metrics(r, 0.01, 0.005, 100.0)
    assert m["cycles_counted"] > 100
    assert m["amplification_commanded"] == pytest.approx([3.0, 3.0], abs=0.05)
    assert m["estimate_error_mean"] < 0.05
    assert m["saturated_fraction"] == 0.0


def test_integer_time_grid_and_output_interval(system):
    r = cosim(system, stop_time=0.01, output_interval=3)
    assert np.array_equal(r.time[:-1], np.arange(0, 100, 3) * 1e-4)
    assert r.time[-1] == 100 * 1e-4


def test_one_set_and_one_get_per_fmu_per_step(system, monkeypatch):
    import comanip.orchestrator.cosim.master as master

    calls, labels = {}, {}
    original = master._raw

    def counting(function):
        raw = original(function)
        key = labels.get(id(function))
        if key is None:
            return raw

        def call(*args):
            calls[key] = calls.get(key, 0) + 1
            return raw(*args)

        return call

    monkeypatch.setattr(master, "_raw", counting)
    with CoSimulation(system, MasterOptions(stop_time=0.002)) as sim:
        for inst in sim.order:
            labels[id(inst.c_set["Real"])] = (inst.name, "set")
            labels[id(inst.c_get["Real"])] = (inst.name, "get")
            labels[id(inst.c_do_step)] = (inst.name, "doStep")
        sim.run()
    for inst in ("Plant", "Human", "Controller"):
        assert [calls[(inst, w)] for w in ("set", "doStep", "get")] == [20, 20, 20]


def test_unknown_parameter_and_bad_value_are_errors(system):
    with pytest.raises(SimulationError, match="no variable 'bogus'"):
        cosim(system, stop_time=0.001, parameters={"Plant.bogus": 1.0})
    with pytest.raises(SimulationError, match="parameter T0 = 0.02 is out of range"):
        cosim(system, stop_time=0.001, parameters={"Controller.T0": 0.02})


def test_failing_fmu_keeps_partial_result(system):
    # q2_0 = q1_0: the arm starts stretched, J is singular, the controller refuses its first step
    with pytest.raises(SimulationError, match="singular") as info:
        cosim(system, stop_time=0.01, parameters={"Plant.q2_0": 0.5235987755982988})
    part = info.value.result
    assert part is not None and part.info["complete"] is False and len(part) >= 1
