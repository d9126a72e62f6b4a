"""Human model: exact ZOH discretisation of H(s), saturation, minimum-jerk target."""

import numpy as np
import pytest
from scipy import signal

from plant.human import HumanOperator, HumanParams, minimum_jerk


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
    assert minimum_jerk(0.0, 0.6) == 0.0
    assert minimum_jerk(0.3, 0.6) == pytest.approx(0.5)
    assert minimum_jerk(0.6, 0.6) == 1.0
    assert minimum_jerk(5.0, 0.6) == 1.0
    assert minimum_jerk(0.0, 0.0) == 1.0
    s = [minimum_jerk(t, 0.6) for t in np.linspace(0, 0.6, 61)]
    assert np.all(np.diff(s) >= 0)


def test_target_starts_at_first_sample():
    human = HumanOperator(HumanParams(), h=1e-4)
    _, _, xd, yd = human.step(0.0, 0.25, 0.8)
    assert (xd, yd) == (0.25, 0.8)
    assert human.target(0.6) == pytest.approx((0.45, 0.6))
