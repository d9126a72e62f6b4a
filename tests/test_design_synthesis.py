"""Gain synthesis (LMIs in Q = P^-1, Y = K Q), verified by the analysis and by the core's closed loop."""

import cvxpy as cp
import numpy as np
import pytest
from comanip.controller.design import DesignInfeasible, SolverFailed, cartesian_arm_inertia, sample_analysis, synthesize
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
from comanip.plant.integrator import ArmPlant
from comanip.plant.mass_laws import ConstantMass
from comanip.plant.validation import ParameterError
from helpers import ConstantForceHuman

M_MIN, M_MAX = 10.0, 50.0
H = 1e-4
# (p, K_p, rho): rho chosen so that the sampled loop at h = 1e-4 s is stable over the range
# (checked below with the sampling tool; p = 2 at rho = 4000 would not be).
CASES = [(1, -5.0, 4000.0), (2, 0.0, 2000.0), (3, 0.0, 1000.0)]
F_H = (10.0, -5.0)  # N


@pytest.fixture(scope="module")
def designs():
    return {p: synthesize(p, kp, M_MIN, M_MAX, rho) for p, kp, rho in CASES}


@pytest.mark.parametrize("p, K_p, rho", CASES)
def test_synthesis_reaches_the_wanted_rho(designs, p, K_p, rho):
    s = designs[p]
    assert len(s.gains) == p + 1 and s.gains[-1] == K_p
    assert all(k > 0 for k in s.gains[:-1])  # K_i >= 0 for i < p (and K_0 > 0)
    a = s.analysis
    assert a.certified and a.rho == rho
    assert a.rho_max >= rho
    # the bound of eq. 18 with its sqrt(kappa) factor holds for the exact worst settling over the masses
    assert a.settling_time_exact_s <= a.settling_time_bound_beta_s


def test_p1_synthesis_is_the_smallest_K0(designs):
    # p = 1: eq. 15 at the slow vertex needs K_0 >= rho (M_max + K_1)/2; posed at rho (1 + margin).
    s = designs[1]
    assert s.gains[0] == pytest.approx(s.rho_synth * (M_MAX - 5.0) / 2.0, rel=1e-6)


@pytest.mark.parametrize("p", [c[0] for c in CASES])
def test_synthesised_gains_give_a_stable_sampled_loop(designs, p):
    s = designs[p]
    r = sample_analysis(s.gains, M_MIN, M_MAX, H, arm_inertia=[0.0] + cartesian_arm_inertia())
    assert r.stable and r.worst_radius < 0.96


def _settled_after(result, axis, force):
    err = np.abs(result[f"Controller.F_hat_{axis}"] - force) / abs(force)
    above = np.nonzero(err > 0.05)[0]
    return result.time[above[-1] + 1] if len(above) else 0.0


@pytest.mark.parametrize("p", [c[0] for c in CASES])
@pytest.mark.parametrize("m", [M_MIN, 30.0, M_MAX])
def test_closed_loop_estimates_a_constant_force_within_the_settling_bound(designs, p, m):
    s = designs[p]
    bound = s.analysis.settling_time_bound_s
    params = {"Controller.T": 1.0, "Controller.T0": 0.5, "Controller.h": H, "Controller.p": p}
    params.update({f"Controller.K_{i}": k for i, k in enumerate(s.gains)})
    r = simulate_closed_loop(
        params, stop_time=3.0 * bound, h=H, plant=ArmPlant(mass_law=ConstantMass(m)), human=ConstantForceHuman(*F_H)
    )
    assert r["Controller.phase"].max() == 0  # the whole run is one estimation window
    for axis, force in zip("xy", F_H):
        t_settle = _settled_after(r, axis, force)
        assert 0.0 < t_settle <= bound
        tail = r.time >= bound
        assert np.abs(r[f"Controller.F_hat_{axis}"][tail] - force).max() <= 0.05 * abs(force)


@pytest.mark.parametrize(
    "args, name",
    [
        ((0, -5.0, M_MIN, M_MAX, 1000.0), "p"),
        ((6, 0.0, M_MIN, M_MAX, 1000.0), "p"),
        ((1, -10.0, M_MIN, M_MAX, 1000.0), "K_1"),  # M_min <= -K_p
        ((2, -12.0, M_MIN, M_MAX, 1000.0), "K_2"),
        ((1, 0.0, M_MIN, M_MAX, 0.0), "rho"),
        ((1, 0.0, -1.0, M_MAX, 1000.0), "M_min"),
    ],
)
def test_invalid_synthesis_requests(args, name):
    with pytest.raises(ParameterError) as exc:
        synthesize(*args)
    assert exc.value.name == name


def test_solver_exception_is_a_solver_failure_not_infeasible(monkeypatch):
    def broken(self, *args, **kwargs):
        raise cp.error.SolverError("simulated breakdown")

    monkeypatch.setattr(cp.Problem, "solve", broken)
    with pytest.raises(SolverFailed, match=r"^solver failed: "):
        synthesize(2, 0.0, M_MIN, M_MAX, 1000.0)


def test_infeasible_status_is_reported_as_infeasible(monkeypatch):
    def infeasible(self, *args, **kwargs):
        self._status = "infeasible"

    monkeypatch.setattr(cp.Problem, "solve", infeasible)
    with pytest.raises(DesignInfeasible, match=r"^infeasible: no gains K_0..K_1 satisfy eq. 15 at rho = 1000"):
        synthesize(2, 0.0, M_MIN, M_MAX, 1000.0)
