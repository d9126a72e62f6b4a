"""The estimator of eqs. 11-13 and the cyclic schedule of eqs. 27, 31, sampled at h."""

import numpy as np
import pytest
from comanip.controller.estimator import IntegratorChainEstimator, psi
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
from comanip.plant.integrator import ArmPlant
from comanip.plant.mass_laws import ConstantMass, ExponentialMass, PiecewiseLinearMass

from tests.helpers import ConstantForceHuman

H = 1e-4
LONG_WINDOW = {"Controller.T": 0.1, "Controller.T0": 0.05}  # 50 ms of estimation: > 5 settling times


def run_constant_force(mass_law, force=(30.0, -20.0), params=LONG_WINDOW, stop=0.05):
    plant = ArmPlant(mass_law=mass_law)
    return simulate_closed_loop(params, stop_time=stop, h=H, plant=plant, human=ConstantForceHuman(*force))


@pytest.mark.parametrize("law", [ConstantMass(m) for m in (10.0, 20.0, 30.0, 40.0, 50.0)]
                         + [ExponentialMass(10.0, 40.0, 2.0), ExponentialMass(10.0, 40.0, 0.01),
                            PiecewiseLinearMass([0.0, 0.02, 0.04], [50.0, 10.0, 30.0])],
                         ids=lambda law: f"{type(law).__name__}{law.bounds()}")
def test_constant_force_estimated_exactly_corollary1(law):
    """Error < 1e-6 relative after 5 settling times (5 * 3 ms), constant and time-varying mass."""
    r = run_constant_force(law)
    after = r.time >= 0.015
    for ax, f in (("x", 30.0), ("y", -20.0)):
        err = np.abs(r[f"Controller.F_hat_{ax}"][after][:-1] - f) / abs(f)
        assert err.max() < 1e-6


@pytest.mark.parametrize("m", [10.0, 25.0, 50.0])
def test_paper_gains_settle_to_5_percent_within_3ms(m):
    r = run_constant_force(ConstantMass(m), stop=0.006)
    for ax, f in (("x", 30.0), ("y", -20.0)):
        err = np.abs(r[f"Controller.F_hat_{ax}"] - f) / abs(f)
        late = r.time >= 0.003
        assert err[late][:-1].max() < 0.05
        assert err[0] > 0.5  # it really starts from zero


def test_psi_paper_value():
    assert psi(0.01, 0.005, 3.0) == pytest.approx(7.0, rel=1e-12)


@pytest.mark.parametrize("m", [10.0, 30.0, 50.0])
def test_average_robot_force_is_phi_times_constant_human_force(m):
    """Mean F_R over a full cycle = Phi F_H to within 1 %, once estimation has settled."""
    force = (25.0, 15.0)
    r = run_constant_force(ConstantMass(m), force=force, params={}, stop=0.1)
    for ax, f in zip("xy", force):
        fr = r[f"Controller.F_R_{ax}"][:1000].reshape(-1, 100).mean(axis=1)
        assert np.all(np.abs(fr[1:] / (3.0 * f) - 1.0) < 0.01), fr / f


@pytest.mark.parametrize("p", [1, 2, 3])
def test_chain_equilibrium_any_p(p):
    """m eta^(p) = F_hat + F_H of eq. 10, simulated in 1-D: K_0 eta -> F_H for any p."""
    # poles near -1000 rad/s for m = 20 kg: (m + K_p)(s + 1000)^p
    gains = {1: [1e5, -5.0], 2: [2.1e7, 4.2e4, 1.0], 3: [2.1e10, 6.3e7, 6.3e4, 1.0]}[p]
    est = IntegratorChainEstimator(gains, 1e-5)
    m, fh, acc = 20.0, 12.0, 0.0
    for _ in range(20000):
        force = est.update(acc)
        acc = (force + fh) / m  # the load's acceleration under the applied force, seen next sample
    assert est.estimate == pytest.approx(fh, rel=1e-6)
