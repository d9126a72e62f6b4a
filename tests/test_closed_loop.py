"""The in-process closed loop: the yardstick for the co-simulation."""

import numpy as np
import pytest
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop


@pytest.fixture(scope="module")
def paper_runs():
    return {mode: simulate_closed_loop(stop_time=0.5, mode=mode) for mode in (0, 1)}


def window_end_rows(result, n_T=100, n_T0=50):
    """Rows of the first amplification step of each cycle: the estimate held at kT + T0."""
    k = np.arange(len(result))
    return np.where(k % n_T == n_T0)[0]


def test_estimate_tracks_human_force_at_window_ends(paper_runs):
    r = paper_runs[1]
    rows = window_end_rows(r)
    for ax in "xy":
        fh, est = r[f"Human.F_H_{ax}"][rows], r[f"Controller.F_hat_{ax}"][rows]
        big = np.abs(fh) > 1.0
        assert big.sum() > 30
        rel = np.abs(est[big] - fh[big]) / np.abs(fh[big])
        assert rel.mean() < 0.05


def test_baseline_has_no_robot_force(paper_runs):
    r = paper_runs[0]
    assert np.all(r["Controller.F_R_x"] == 0) and np.all(r["Controller.F_hat_y"] == 0)
    assert np.abs(r["Human.F_H_x"]).max() == pytest.approx(100.0)  # the baseline saturates


def test_es_lightens_the_load(paper_runs):
    es, base = paper_runs[1], paper_runs[0]
    assert np.abs(es["Human.F_H_x"]).max() < 0.7 * np.abs(base["Human.F_H_x"]).max()


def test_rows_time_is_integer_steps():
    r = simulate_closed_loop(stop_time=0.01, output_interval=7)
    assert np.array_equal(r.time[:-1], np.arange(0, 100, 7) * 1e-4)
    assert r.time[-1] == 100 * 1e-4


def test_jacobi_differs_by_one_step_of_delay():
    gs = simulate_closed_loop(stop_time=0.05, scheme="gauss-seidel")
    ja = simulate_closed_loop(stop_time=0.05, scheme="jacobi")
    assert ja["Controller.tau1"][0] == 0.0
    d = np.abs(gs["Plant.x"] - ja["Plant.x"]).max()
    assert 0 < d < 1e-3


def test_halving_internal_step_changes_10s_trajectory_below_1e_9m():
    a = simulate_closed_loop(stop_time=10.0, output_interval=50)
    b = simulate_closed_loop({"Plant.substeps": 2}, stop_time=10.0, output_interval=50)
    d = np.hypot(a["Plant.x"] - b["Plant.x"], a["Plant.y"] - b["Plant.y"])
    assert d.max() < 1e-9
