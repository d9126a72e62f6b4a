"""Human model: exact ZOH discretisation of H(s), saturation, minimum-jerk target."""

import numpy as np
import pytest
from comanip.plant.human import HumanOperator, HumanParams, minimum_jerk
from scipy import signal


def test_lead_lag_matches_scipy_zoh_discretisation():
    params = HumanParams(F_max=1e9, dx_d=0.0, dy_d=0.0, t_move=0.0)
    h = 1e-3
    human = HumanOperator(params, h=h)
    num, den = [params.K * params.T_z, params.K], [params.T_p, 1.0]
    bd, ad, _ = signal.cont2discrete((num, den), h, method="zoh")
    rng = np.random.default_rng(1)
    xs = rng.normal(0, 0.01, 300)
    errs = -xs  # x_d = x(0) + 0 = origin; origin is the first sample
    human.step(0.0, 0.0, 0.0)  # origin at (0, 0), zero error
    human.reset()
    human.origin = (0.0, 0.0)
    got = [human.step(k * h, x, 0.0)[0] for k, x in enumerate(xs)]
    want = signal.lfilter(bd.ravel(), ad, errs)
    assert np.allclose(got, want, rtol=1e-10, atol=1e-9)


def test_saturation_at_f_max():
    human = HumanOperator(HumanParams(dx_d=1.0, dy_d=-1.0, t_move=0.0), h=1e-4)
    fx, fy, xd, yd = human.step(0.0, 0.0, 0.0)
    assert (fx, fy) == (100.0, -100.0)
    assert (xd, yd) == (1.0, -1.0)


def test_minimum_jerk_profile():
    T = 0.6
    assert minimum_jerk(0.0, T) == 0.0 and minimum_jerk(T, T) == 1.0 and minimum_jerk(5.0, T) == 1.0
    assert minimum_jerk(-1.0, T) == 0.0
    assert minimum_jerk(0.0, 0.0) == 1.0  # t_move = 0: a step
    # the minimum-jerk move's defining property: zero velocity and zero acceleration at both ends
    d = 1e-5
    for t in (0.0, T):
        s = [minimum_jerk(t + i * d, T) for i in (-2, -1, 0, 1, 2)]
        velocity_one_sided = (s[3] - s[2]) / d if t == 0.0 else (s[2] - s[1]) / d
        accel_one_sided = (s[4] - 2 * s[3] + s[2]) / d**2 if t == 0.0 else (s[2] - 2 * s[1] + s[0]) / d**2
        assert abs(velocity_one_sided) < 1e-6 and abs(accel_one_sided) < 1e-2
    # where it differs from other S-curves: 10 s^3 - 15 s^4 + 6 s^5 at s = 1/4 (smoothstep 3s^2 - 2s^3: 0.15625)
    assert minimum_jerk(0.25 * T, T) == pytest.approx(53 / 512, rel=1e-12)
    assert minimum_jerk(0.5 * T, T) == pytest.approx(0.5)
    s = [minimum_jerk(t, T) for t in np.linspace(0, T, 61)]
    assert np.all(np.diff(s) >= 0)


def test_target_starts_at_first_sample():
    human = HumanOperator(HumanParams(), h=1e-4)
    _, _, xd, yd = human.step(0.0, 0.25, 0.8)
    assert (xd, yd) == (0.25, 0.8)
    assert human.target(0.6) == pytest.approx((0.45, 0.6))
