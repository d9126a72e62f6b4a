"""The sampled-data estimator loop: its matrix, the paper gains' limits, and agreement with the core's closed loop."""

import numpy as np
import pytest
from comanip.controller.controller import ControllerFault
from comanip.controller.design import (
    cartesian_arm_inertia,
    loop_matrix,
    plot_spectral_radius,
    sample_analysis,
    spectral_radius,
)
from comanip.controller.estimator import IntegratorChainEstimator
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
from comanip.plant.integrator import ArmPlant, PlantDiverged
from comanip.plant.mass_laws import ConstantMass
from comanip.plant.validation import SingularJacobianError
from helpers import ConstantForceHuman

PAPER_GAINS = [1e5, -5.0]
M_MIN, M_MAX = 10.0, 50.0
ARM = cartesian_arm_inertia()  # eigenvalues of J^-T M_R J^-1 at the paper's pose [kg]


def test_paper_arm_cartesian_inertia():
    # M_R = diag(0.96, 0.24) kg m^2 at theta2 - theta1 = pi/2, J = 0.6 x a rotation: 0.24/0.36 and 0.96/0.36.
    assert ARM == pytest.approx([0.24 / 0.36, 0.96 / 0.36])


@pytest.mark.parametrize("m, h", [(10.0, 1e-4), (5.0, 1e-4), (50.0, 3e-4), (4.0, 2e-5)])
def test_p1_characteristic_polynomial(m, h):
    # Pure load, p = 1: m z^2 + (K_0 h + K_1 - m) z - K_1 = 0.
    K0, K1 = PAPER_GAINS
    coeffs = np.poly(loop_matrix(PAPER_GAINS, m, h)) * m
    assert coeffs == pytest.approx([m, K0 * h + K1 - m, -K1])


@pytest.mark.parametrize(
    "gains, lam", [([1e5, -5.0], 0.0), ([1.5e8, 1.07e5, 0.0], 0.0), ([4.9e10, 1.15e8, 8.4e4, 3.0], 2.0)]
)
def test_loop_matrix_reproduces_the_estimator_recursion(gains, lam):
    # Run the core's IntegratorChainEstimator against an exact zero-order-hold 1-D plant
    # (m + Lambda) v' = F_k + F_H + Lambda a_k, and compare with s_{k+1} = Phi s_k + Gamma F_H.
    m, h, F = 20.0, 1e-4, 7.0
    p = len(gains) - 1
    est = IntegratorChainEstimator(gains, h)
    Phi = loop_matrix(gains, m, h, lam)
    Gamma = np.zeros(p + 1)
    Gamma[p] = 1.0 / (m + lam)
    Gamma[:p] = [h ** (p - i) / (m + lam) for i in range(p)]  # a_{k+1} fed down the chain
    v_prev, v, a = 0.0, 0.0, 0.0
    s = np.zeros(p + 1)
    force = est.update(0.0)
    for _ in range(60):
        v_prev, v = v, v + h * (force + F + lam * a) / (m + lam)  # plant over one step, inputs held
        a = (v - v_prev) / h  # backward difference
        force = est.update(a)
        s = Phi @ s + Gamma * F
        assert s == pytest.approx(np.array(est.eta + [a]), rel=1e-9, abs=1e-15)


def test_paper_gains_are_stable_at_1e_4_with_limits_5_kg_and_0_3_ms():
    r = sample_analysis(PAPER_GAINS, M_MIN, M_MAX, 1e-4)
    assert r.stable and r.worst_radius < 1.0
    assert len(r.spectral_radius) >= 10 and all(len(row) == 2 for row in r.spectral_radius)
    assert r.min_stable_mass == pytest.approx(5.0, rel=1e-4)  # |z|^2 = -K_1/m
    assert r.max_stable_step_s == pytest.approx(3e-4, rel=1e-4)  # Jury: h < (2 M_min - 2 K_1)/K_0


def test_arm_inertia_raises_the_step_limit_only():
    r = sample_analysis(PAPER_GAINS, M_MIN, M_MAX, 1e-4, arm_inertia=ARM)
    assert r.stable
    assert r.min_stable_mass == pytest.approx(5.0, rel=1e-4)  # root (Lambda - K_1)/(m + Lambda): still m > 5
    assert 3.2e-4 < r.max_stable_step_s < 3.3e-4


def test_top_gain_above_the_mass_is_unstable_at_any_step():
    # As h -> 0 an eigenvalue tends to -K_p/m: |K_p| < m is needed whatever h.
    r = sample_analysis([1e5, 12.0], M_MIN, M_MAX, 1e-5)
    assert not r.stable
    assert r.max_stable_step_s is None
    # Jury for m z^2 + (K_0 h + K_1 - m) z - K_1: m > K_1 and 2 m > K_0 h + 2 K_1, i.e. m > 12.5 kg here.
    assert r.min_stable_mass == pytest.approx(12.0 + 1e5 * 1e-5 / 2.0, rel=1e-4)


# ----------------------------------------------------------------------------- against the core's closed loop

DIVERGED = (ControllerFault, PlantDiverged, SingularJacobianError)


def _closed_loop_diverges(gains, m, h, steps=1200, force=(10.0, 5.0), host_delay=0, compensation=0):
    """True if the in-process closed loop (arm + load m, constant-force human) blows up within ``steps``.

    host_delay: 0 Gauss-Seidel, 1 Jacobi, 2 Jacobi with one more step; compensation: Controller.delay_steps.
    """
    p = len(gains) - 1
    params = {"Controller.T": 2000 * h, "Controller.T0": 1000 * h, "Controller.h": h, "Controller.p": p,
              "Controller.delay_steps": compensation}
    params.update({f"Controller.K_{i}": k for i, k in enumerate(gains)})
    scheme = "jacobi" if host_delay else "gauss-seidel"
    try:
        r = simulate_closed_loop(
            params, stop_time=steps * h, h=h, plant=ArmPlant(mass_law=ConstantMass(m)),
            human=ConstantForceHuman(*force), scheme=scheme, extra_delay=max(0, host_delay - 1),
        )
    except DIVERGED:
        return True
    except ValueError as exc:  # math.sin of an infinite angle inside a Runge-Kutta stage (see README)
        if "math domain error" in str(exc):
            return True
        raise
    err = np.abs(r["Controller.F_hat_x"] - force[0])
    return bool(err[-100:].max() > 100.0 * abs(force[0]))


CLOSED_LOOP_CASES = [
    # gains, m [kg], h [s]
    (PAPER_GAINS, 4.5, 1e-4),  # below the 5 kg limit: unstable
    (PAPER_GAINS, 5.5, 1e-4),  # just above it: stable
    (PAPER_GAINS, 10.0, 2e-4),  # below the 0.3 ms limit: stable
    (PAPER_GAINS, 10.0, 3.4e-4),  # above the limit (also with the arm's inertia): unstable
    ([1.5e8, 1.07e5, 0.0], 10.0, 1e-4),  # p = 2 synthesised for rho = 2000: stable
    ([6.03e8, 2.137e5, 0.0], 10.0, 1e-4),  # p = 2 synthesised for rho = 4000: unstable at 1e-4 s
]


@pytest.mark.parametrize("gains, m, h", CLOSED_LOOP_CASES)
def test_sampled_prediction_agrees_with_the_closed_loop(gains, m, h):
    predicted_unstable = spectral_radius(gains, m, h) >= 1.0
    with_arm_unstable = max(spectral_radius(gains, m, h, lam) for lam in ARM) >= 1.0
    assert predicted_unstable == with_arm_unstable  # the cases are clear for both models
    assert _closed_loop_diverges(gains, m, h) == predicted_unstable


def test_arm_inertia_model_is_exact_where_the_pure_load_is_conservative():
    # h = 0.32 ms at 10 kg: the pure-load model says unstable, the model with the arm's
    # Cartesian inertia (compensated one step late by C_lin) says stable -- and it is.
    h, m = 3.2e-4, 10.0
    assert spectral_radius(PAPER_GAINS, m, h) > 1.0
    assert max(spectral_radius(PAPER_GAINS, m, h, lam) for lam in ARM) < 1.0
    assert not _closed_loop_diverges(PAPER_GAINS, m, h)


def test_plot_is_written(tmp_path):
    out = plot_spectral_radius(tmp_path / "radius.png", PAPER_GAINS, M_MIN, M_MAX, 1e-4, n=40)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


# ----------------------------------------------------------------------------- the host's delay

# host delay D, controller's delay_steps D^, load m [kg]: each clearly on one side (radius in the comment)
DELAY_CASES = [
    (1, 0, 10.0),  # the paper's controller in a Jacobi host at the paper's final load: 1.065, unstable
    (1, 0, 15.0),  # ... at 15 kg: 0.93, stable
    (1, 1, 10.0),  # told the delay: 0.72 (worst with the arm), stable
    (2, 1, 10.0),  # one step more than told: 0.93, stable
    (0, 1, 10.0),  # one step less than told: 0.92, stable
    (0, 2, 30.0),  # two steps less than told: 1.07, unstable
    (1, 2, 10.0),  # 1.15, unstable
    (2, 2, 10.0),  # 0.88, stable
]


@pytest.mark.parametrize("host_delay, compensation, m", DELAY_CASES)
def test_delayed_prediction_agrees_with_the_closed_loop(host_delay, compensation, m):
    radii = [spectral_radius(PAPER_GAINS, m, 1e-4, lam, host_delay, compensation, M_MIN) for lam in [0.0, *ARM]]
    predicted_unstable = min(radii) >= 1.0
    assert predicted_unstable == (max(radii) >= 1.0)  # a clear case for every model of the arm
    assert _closed_loop_diverges(PAPER_GAINS, m, 1e-4, host_delay=host_delay, compensation=compensation) \
        == predicted_unstable


@pytest.mark.parametrize("D, Dh", [(1, 0), (2, 0), (1, 1), (2, 1), (0, 1), (1, 2), (3, 2)])
@pytest.mark.parametrize("m", [10.0, 35.0])
def test_p1_delayed_characteristic_polynomial(D, Dh, m):
    # Pure load, p = 1, derived by hand in z^-1: with the plant a = z^(-1-D) F / m, the predictor
    # a^ = a + z^-1 (1 - z^-Dh) F / m^ and F = -(K_0 h / (1 - z^-1) + K_1) a^:
    # (1 - z^-1) m m^ + (K_0 h + K_1 (1 - z^-1)) (m^ z^(-1-D) + m z^-1 (1 - z^-Dh)) = 0.
    K0, K1 = PAPER_GAINS
    h, m_hat = 1e-4, 12.0
    n = max(D, Dh) + 3
    one_minus = np.zeros(n)
    one_minus[:2] = [1.0, -1.0]
    g = K0 * h * np.eye(n)[0] + K1 * one_minus
    bracket = m_hat * np.eye(n)[1 + D] + m * (np.eye(n)[1] - np.eye(n)[1 + Dh])
    poly = m * m_hat * one_minus + np.convolve(g, bracket)[:n]
    roots = np.roots(np.trim_zeros(poly, "b"))
    eig = np.linalg.eigvals(loop_matrix(PAPER_GAINS, m, h, 0.0, D, Dh, m_hat))
    eig = eig[np.abs(eig) > 1e-9]  # the extra states (delayed copies) add eigenvalues 0
    assert sorted(np.round(np.abs(eig), 9)) == pytest.approx(sorted(np.round(np.abs(roots), 9)), abs=1e-8)
    assert len(eig) == len(roots)


def test_an_exact_predictor_removes_the_delay():
    # With m^ = m the prediction is exact: the loop is the undelayed one (plus eigenvalues 0).
    for D in (1, 2, 3):
        assert spectral_radius(PAPER_GAINS, 20.0, 1e-4, 0.0, D, D, 20.0) == pytest.approx(
            spectral_radius(PAPER_GAINS, 20.0, 1e-4), rel=1e-9)


def test_the_paper_gains_in_a_jacobi_host():
    # Without compensation one step of host delay needs m > 12.07 kg: the paper's load falls to 10 kg.
    alone = sample_analysis(PAPER_GAINS, M_MIN, M_MAX, 1e-4, arm_inertia=0.0, delay_steps=1, compensation=0)
    assert not alone.stable and alone.worst_radius > 1.06
    assert alone.min_stable_mass == pytest.approx(12.07, abs=0.01)
    # The FMU's default (delay_steps = 1, predictor mass M_min) is stable for hosts adding 0, 1 or 2 steps.
    robust = sample_analysis(PAPER_GAINS, M_MIN, M_MAX, 1e-4, arm_inertia=[0.0, *ARM], delay_steps=[0, 1, 2],
                             compensation=1)
    assert robust.stable and robust.worst_radius < 0.94  # measured 0.932 (host delay 2 at 10 kg)
    assert [d["delay_steps"] for d in robust.by_delay] == [0, 1, 2]
    assert all(d["stable"] for d in robust.by_delay)
    assert robust.predictor_mass == M_MIN
