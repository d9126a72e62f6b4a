"""The full-cycle (Floquet) analysis: the loop it linearises is the simulated one, and its predictions hold.

``comanip design floquet`` predicts the lightest stable constant load from the monodromy matrix of the
complete sampled loop.  Checked here against comanip's own simulation (the in-process closed loop,
the paper scenario with a constant load, 10 s, classified by the sweep's rule): 0.3 kg above the
predicted boundary the run is stable (error not growing over its last second, the human never at its
limit), 0.3 kg below it is not.  docs/stability.md has the whole grid D x D^ x s.
"""

import json

import numpy as np
import pytest
from comanip.controller.design.floquet import CycleLoop, LoopSpec, boundary, monodromy, scheme_for_delay
from comanip.orchestrator.cli import main
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
from comanip.orchestrator.cosim.metrics import mode_metrics
from comanip.orchestrator.sweep.classes import STABLE, point_class


@pytest.mark.parametrize("D, D_hat", [(0, 0), (1, 1), (1, 0), (2, 1), (0, 2)])
def test_the_analysed_loop_is_the_simulated_one_bit_for_bit(D, D_hat):
    flat = {"Controller.delay_steps": D_hat}
    scheme, extra = scheme_for_delay(D)
    ref = simulate_closed_loop(flat, stop_time=0.3, scheme=scheme, extra_delay=extra)
    loop = CycleLoop(LoopSpec(m=10.0, D=D, D_hat=D_hat), fresh=True, flat=flat)
    rows = np.array([loop.step(k) for k in range(3000)])
    assert rows.shape == ref.data[:3000].shape and np.array_equal(rows, ref.data[:3000])


def test_the_monodromy_is_linear_and_the_product_of_the_one_step_maps():
    spec = LoopSpec(m=14.8, D=1, D_hat=0)
    a, b = monodromy(spec, eps=1e-3, method="cycle"), monodromy(spec, eps=1e-2, method="cycle")
    c = monodromy(spec, eps=1e-3, method="product")
    assert a.fixed_point_residual == 0.0
    scale = np.abs(a.matrix).max()
    assert np.abs(a.matrix - b.matrix).max() < 1e-6 * scale and np.abs(a.matrix - c.matrix).max() < 1e-5 * scale
    assert abs(a.spectral_radius - c.spectral_radius) < 1e-5


def _class_of_a_constant_load(spec, m):
    """The sweep's class of the paper scenario (moving target) with a constant load m [kg], 10 s, in process."""
    scheme, extra = scheme_for_delay(spec.D)
    params = {"Plant.m_final": m, "Plant.m_delta": 0.0, "Controller.delay_steps": spec.D_hat}
    params.update({f"Controller.{k}": spec.s * v for k, v in (("l1", 0.6), ("l2", 0.6), ("m1", 2.0), ("m2", 2.0),
                                                              ("J1", 0.06), ("J2", 0.06))})
    try:
        r = simulate_closed_loop(params, stop_time=10.0, scheme=scheme, extra_delay=extra)
    except ArithmeticError:  # the controller's bound: diverged
        return "diverged"
    return point_class("ok", mode_metrics(r, 0.01, 0.005, 100.0))


@pytest.mark.slow
@pytest.mark.parametrize("D, D_hat, s, near", [(1, 0, 1.0, 14.76), (0, 0, 1.2, 10.31), (1, 2, 1.0, 27.70)])
def test_a_load_above_the_predicted_boundary_is_stable_and_one_below_is_not(D, D_hat, s, near):
    spec = LoopSpec(m=near, D=D, D_hat=D_hat, s=s)
    b = boundary(spec, near - 1.5, near + 1.5, n_grid=4, tol=0.01)
    assert b.verdict == "boundary" and b.boundary == pytest.approx(near, abs=0.05)
    assert _class_of_a_constant_load(spec, b.boundary + 0.3) == STABLE
    assert _class_of_a_constant_load(spec, b.boundary - 0.3) != STABLE


def test_a_loop_unstable_over_the_whole_range_is_so_at_its_top():
    spec = LoopSpec(m=60.0, D=1, D_hat=2, s=1.6)
    assert boundary(spec, 40.0, 60.0, n_grid=3).verdict == "unstable over the range"
    assert _class_of_a_constant_load(spec, 60.0) == "diverged"


def test_design_floquet_answers_in_json_and_by_exit_status(capsys):
    assert main(["design", "floquet", "--delay-steps", "1", "--compensation", "0", "--mass", "16", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["stable"] and d["spectral_radius"] < 1 and d["compensation"] == 0 and d["mass_kg"] == 16.0
    assert main(["design", "floquet", "--delay-steps", "1", "--compensation", "0", "--mass", "13"]) == 1
    assert "UNSTABLE" in capsys.readouterr().out
    assert main(["design", "floquet", "--delay-steps", "1", "--compensation", "2", "--model-error", "1.6",
                 "--mass-range", "40", "60", "--grid", "3", "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["verdict"] == "unstable over the range" and d["mass_boundary_kg"] is None
    assert main(["design", "floquet", "--set", "Controller.T0=0.02"]) == 2
    assert "parameter T0 = 0.02 is out of range" in capsys.readouterr().err


def test_design_sample_says_it_covers_the_estimation_loop_only(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["design", "sample", "--help"])
    assert stop.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "estimation loop alone" in text and "does not cover the whole cycle" in text and "design floquet" in text
