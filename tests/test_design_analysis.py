"""LMI analysis of the estimator (Theorem 2, eqs. 15-19) and the cycle rules (Section IV-B, eq. 31)."""

import math

import cvxpy as cp
import numpy as np
import pytest
from comanip.controller.design import (
    SolverFailed,
    analyze,
    cycle_check,
    error_dynamics_matrix,
    lmi_residual,
    settling_time_5pct,
    step_error,
    vertex_matrices,
)
from comanip.plant.validation import ParameterError

PAPER_GAINS = [1e5, -5.0]  # K_0, K_1 (Section V)
M_MIN, M_MAX = 10.0, 50.0


@pytest.fixture(scope="module")
def paper_max():
    return analyze(PAPER_GAINS, M_MIN, M_MAX)


@pytest.fixture(scope="module")
def paper_4000():
    return analyze(PAPER_GAINS, M_MIN, M_MAX, rho=4000.0)


# ----------------------------------------------------------------------------- the paper's example


def test_vertices_are_eqs_16_17():
    A1, A2 = vertex_matrices(PAPER_GAINS, M_MIN, M_MAX)
    assert A1 == pytest.approx(np.array([[-1e5 / 45.0]]))  # alpha_lo = 1/(M_max + K_1)
    assert A2 == pytest.approx(np.array([[-1e5 / 5.0]]))  # alpha_hi = 1/(M_min + K_1)
    A = error_dynamics_matrix([2.0, 3.0, 4.0, 1.0], 9.0)  # p = 3: companion, last row -K_i/(m + K_p)
    assert A == pytest.approx(np.array([[0, 1, 0], [0, 0, 1], [-0.2, -0.3, -0.4]]))


def test_P_1_satisfies_eq_15_at_rho_4000():
    # P A_i + A_i^T P + rho P = 2 A_i + 4000 <= 0 with P = 1, checked directly on both vertices.
    for A in vertex_matrices(PAPER_GAINS, M_MIN, M_MAX):
        assert 2.0 * A[0, 0] + 4000.0 <= 0.0
        assert lmi_residual([[1.0]], A, 4000.0) <= 0.0


def test_paper_feasible_at_4000_with_P_1(paper_4000):
    a = paper_4000
    assert a.certified and a.reason == ""
    assert a.rho == 4000.0
    assert np.array(a.P) == pytest.approx(np.array([[1.0]]))
    assert a.lambda_min == pytest.approx(1.0) and a.lambda_max == pytest.approx(1.0)


def test_paper_bounds_at_4000(paper_4000):
    a = paper_4000
    assert a.settling_time_bound_s == pytest.approx(0.003)  # 3 * 4/rho
    assert a.T0_min_s == pytest.approx(0.003)  # the paper's T0 = 5 ms > T_s
    assert a.iss_gain == pytest.approx(0.001)  # ultimate bound 0.001 sup |u'| (P = 1)
    assert a.beta_coefficient == pytest.approx(1.0) and a.beta_rate == pytest.approx(1000.0)  # r e^{-1000 t}


def test_paper_rho_max_is_2K0_over_Mmax_plus_K1(paper_max):
    expected = 2.0 * 1e5 / (M_MAX - 5.0)
    assert paper_max.certified
    assert paper_max.rho_max == pytest.approx(expected, rel=1e-3)
    assert paper_max.rho_max <= expected * (1 + 1e-9)


def test_rho_above_rho_max_is_not_certified(paper_max):
    a = analyze(PAPER_GAINS, M_MIN, M_MAX, rho=1.01 * paper_max.rho_max)
    assert not a.certified
    assert "largest feasible rho" in a.reason


def test_paper_exact_settling_is_worst_at_M_max(paper_max):
    # p = 1: e(t) = U exp(-K_0 t/(m + K_1)), 5 % at ln(20) (m + K_1)/K_0, slowest at M_max.
    a = paper_max
    assert a.settling_time_exact_s == pytest.approx(math.log(20.0) * 45.0 / 1e5, rel=1e-6)
    assert a.settling_worst_mass_kg == M_MAX
    assert a.settling_vertices_s["M_min"] == pytest.approx(math.log(20.0) * 5.0 / 1e5, rel=1e-6)
    assert a.settling_time_exact_s < a.settling_time_bound_s


# ----------------------------------------------------------------------------- settling time


def test_settling_time_of_a_critically_damped_error():
    # p = 2 with a double pole at -w: e(t) = (1 + w t) e^{-w t}; 5 % where that equals 0.05.
    w, m = 1000.0, 10.0
    t = settling_time_5pct(error_dynamics_matrix([w * w * m, 2.0 * w * m, 0.0], m))
    assert (1.0 + w * t) * math.exp(-w * t) == pytest.approx(0.05, rel=1e-7)


def test_settling_time_of_an_oscillating_error_is_the_last_crossing():
    A = error_dynamics_matrix([1e6, 200.0, 0.0], 1.0)  # zeta = 0.1, w = 1000 rad/s
    ts = settling_time_5pct(A)
    grid = np.linspace(ts, 4 * ts, 3000)
    assert np.abs(step_error(A, grid[1:])).max() < 0.05
    assert abs(step_error(A, [ts])[0]) == pytest.approx(0.05, rel=1e-6)


def test_not_hurwitz_has_infinite_settling_time():
    assert settling_time_5pct(error_dynamics_matrix([1.0, 0.0, 0.0], 1.0)) == math.inf


# ----------------------------------------------------------------------------- p >= 2


def test_p2_certificate_is_a_valid_common_P():
    gains = [1.5e8, 1.07e5, 0.0]
    a = analyze(gains, M_MIN, M_MAX, rho=2000.0)
    assert a.certified and a.rho_max > 2000.0
    for A in vertex_matrices(gains, M_MIN, M_MAX):
        assert lmi_residual(a.P, A, a.rho) <= 1e-6
    assert np.linalg.eigvalsh(np.array(a.P)).min() > 0
    # eq. 19 as a bound: the error's steady state under a unit input B v = e_p stays within it at every mass
    for m in np.linspace(M_MIN, M_MAX, 9):
        A = error_dynamics_matrix(gains, m)
        B = np.zeros(len(A))
        B[-1] = 1.0
        assert np.linalg.norm(np.linalg.solve(A, -B)) <= a.iss_gain
    assert a.settling_time_exact_s < a.settling_time_bound_s


# ----------------------------------------------------------------------------- not certifiable


def test_vertex_not_hurwitz_is_not_certifiable():
    a = analyze([1e5, 0.0, 0.0], M_MIN, M_MAX)  # p = 2, K_1 = 0: an undamped oscillator
    assert not a.certified and a.rho_max == 0.0
    assert "not Hurwitz" in a.reason and "A_1" in a.reason


def test_no_common_P_is_not_certifiable():
    # p = 3 near the Hurwitz boundary alpha K_1 K_2 = K_0, over a wide alpha range.
    gains, lo, hi = [0.5, 1.0, 1.0, 0.0], 1.0, 1.9
    A1, A2 = vertex_matrices(gains, lo, hi)
    assert np.linalg.eigvals(A1).real.max() < 0 and np.linalg.eigvals(A2).real.max() < 0
    # Shorten & Narendra: for a rank-one difference, a common P exists iff A1 A2 has no real negative eigenvalue.
    ev = np.linalg.eigvals(A1 @ A2)
    assert any(abs(z.imag) < 1e-12 and z.real < 0 for z in ev)
    a = analyze(gains, lo, hi)
    assert not a.certified
    assert "no common P" in a.reason


# ----------------------------------------------------------------------------- invalid requests


@pytest.mark.parametrize(
    "gains, lo, hi, name",
    [
        ([1e5, -15.0], 10.0, 50.0, "K_1"),  # M_min + K_p <= 0
        ([1e5, -5.0, 2.0], 10.0, 50.0, "K_1"),  # K_1 < 0 with p = 2 (paper: K_i >= 0 for i < p)
        ([1e5], 10.0, 50.0, "p"),  # p < 1
        ([0.0, 1.0], 10.0, 50.0, "K_0"),
        ([1e5, -5.0], 50.0, 10.0, "M_max"),
    ],
)
def test_invalid_requests_name_the_parameter(gains, lo, hi, name):
    with pytest.raises(ParameterError) as exc:
        analyze(gains, lo, hi)
    assert exc.value.name == name and "out of range" in str(exc.value)


def test_solver_exception_is_reported_as_solver_failure(monkeypatch):
    def broken(self, *args, **kwargs):
        raise cp.error.SolverError("simulated breakdown")

    monkeypatch.setattr(cp.Problem, "solve", broken)
    with pytest.raises(SolverFailed, match=r"^solver failed: .*simulated breakdown"):
        analyze(PAPER_GAINS, M_MIN, M_MAX)


def test_solver_odd_status_is_reported_as_solver_failure(monkeypatch):
    def odd(self, *args, **kwargs):
        self._status = "unbounded"

    monkeypatch.setattr(cp.Problem, "solve", odd)
    with pytest.raises(SolverFailed, match="status 'unbounded'"):
        analyze(PAPER_GAINS, M_MIN, M_MAX)


# ----------------------------------------------------------------------------- the cycle (T, T0)


def test_paper_cycle_psi_7_and_vibration_warning():
    c = cycle_check(0.01, 0.005, 3.0, settling=0.003, h=1e-4)
    assert c.Psi == pytest.approx(7.0)
    assert c.cycle_frequency_hz == pytest.approx(100.0)
    assert len(c.warnings) == 1 and c.warnings[0].startswith("vibration: 1/T = 100 Hz is in the 40-300 Hz band")


def test_cycle_above_300_hz_breaks_no_rule():
    c = cycle_check(0.002, 0.001, 3.0, settling=0.0005)
    assert c.warnings == []
    assert c.Psi == pytest.approx((3.0 * 0.002 + 0.001) / 0.001)


def test_cycle_warns_for_each_broken_rule():
    c = cycle_check(0.1, 0.08, 1.0, settling=0.09)  # 10 Hz, T0 below settling, short amplification
    kinds = sorted(w.split(":")[0] for w in c.warnings)
    assert kinds == ["amplification", "estimation", "human bandwidth", "vibration"]
    assert any("perceptible even at low amplitudes" in w for w in c.warnings)


@pytest.mark.parametrize(
    "T, T0, Phi, h, name",
    [(0.01, 0.01, 3.0, None, "T0"), (0.01, 0.005, -1.0, None, "Phi"), (0.0, 0.005, 3.0, None, "T"),
     (0.01, 0.00505, 3.0, 1e-4, "T0")],
)  # fmt: skip
def test_cycle_rejects_invalid(T, T0, Phi, h, name):
    with pytest.raises(ParameterError) as exc:
        cycle_check(T, T0, Phi, h=h)
    assert exc.value.name == name
