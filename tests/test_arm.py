"""Arm + load dynamics (eqs. 6, 32-35) against an independent Lagrangian derivation."""

import math
import random

import numpy as np
import pytest
import sympy as sp
from comanip.controller.controller import ControllerParams, EstimateScaleController
from comanip.plant.arm import (
    PAPER_ARM,
    ArmParams,
    coriolis,
    forward_dynamics,
    forward_kinematics,
    jacobian,
    kinetic_energy,
    load_terms,
    make_arm_terms,
    mass_matrix,
    tip_velocity,
)
from comanip.plant.integrator import ArmPlant
from comanip.plant.mass_laws import ConstantMass, ExponentialMass

RNG = random.Random(20261213)


def random_state():
    return [RNG.uniform(-math.pi, math.pi) for _ in range(2)] + [RNG.uniform(-3, 3) for _ in range(2)]


def test_mass_matrix_symmetric_positive_definite():
    for _ in range(200):
        th1, th2, _, _ = random_state()
        m11, m12, m22 = mass_matrix(PAPER_ARM, th1, th2)
        assert m11 > 0 and m22 > 0
        assert m11 * m22 - m12 * m12 > 0


def test_load_terms_equal_jacobian_transpose_times_tip_acceleration():
    """P_M = J^T x'' with x'' = J q'' + J' q' (the tip acceleration by finite differences of x')."""
    arm = ArmParams(0.7, 0.45, 2.0, 1.5, 0.08, 0.03)
    for _ in range(50):
        th1, th2, w1, w2 = random_state()
        a1, a2 = RNG.uniform(-5, 5), RNG.uniform(-5, 5)
        eps = 1e-6

        def v(s, th1=th1, th2=th2, w1=w1, w2=w2, a1=a1, a2=a2):
            return tip_velocity(arm, th1 + s * w1, th2 + s * w2, w1 + s * a1, w2 + s * a2)

        vp, vm = v(eps), v(-eps)
        ax, ay = (vp[0] - vm[0]) / (2 * eps), (vp[1] - vm[1]) / (2 * eps)
        j11, j12, j21, j22 = jacobian(arm, th1, th2)
        expect = (j11 * ax + j21 * ay, j12 * ax + j22 * ay)
        got = load_terms(arm, th1, th2, w1, w2, a1, a2)
        assert got == pytest.approx(expect, rel=1e-6, abs=1e-6)


def _lagrangian_dynamics():
    t = sp.symbols("t")
    l1, l2, m1, m2, J1, J2, m = sp.symbols("l1 l2 m1 m2 J1 J2 m", positive=True)
    q1, q2 = sp.Function("q1")(t), sp.Function("q2")(t)
    # centres of mass of the links and the load, absolute angles
    c1 = sp.Matrix([l1 / 2 * sp.cos(q1), l1 / 2 * sp.sin(q1)])
    c2 = sp.Matrix([l1 * sp.cos(q1) + l2 / 2 * sp.cos(q2), l1 * sp.sin(q1) + l2 / 2 * sp.sin(q2)])
    tip = sp.Matrix([l1 * sp.cos(q1) + l2 * sp.cos(q2), l1 * sp.sin(q1) + l2 * sp.sin(q2)])
    T = (
        m1 / 2 * c1.diff(t).dot(c1.diff(t))
        + J1 / 2 * q1.diff(t) ** 2
        + m2 / 2 * c2.diff(t).dot(c2.diff(t))
        + J2 / 2 * q2.diff(t) ** 2
        + m / 2 * tip.diff(t).dot(tip.diff(t))
    )
    tau1, tau2, fx, fy = sp.symbols("tau1 tau2 fx fy")
    Jt = tip.jacobian([q1, q2]).T
    gen = sp.Matrix([tau1, tau2]) + Jt * sp.Matrix([fx, fy])
    eqs = [sp.diff(T.diff(qi.diff(t)), t) - T.diff(qi) - gen[i] for i, qi in enumerate((q1, q2))]
    a1, a2, w1, w2, x1, x2 = sp.symbols("a1 a2 w1 w2 x1 x2")
    subs = {q1.diff(t, 2): a1, q2.diff(t, 2): a2}
    eqs = [e.subs(subs) for e in eqs]
    subs = {q1.diff(t): w1, q2.diff(t): w2}
    eqs = [e.subs(subs) for e in eqs]
    eqs = [e.subs({q1: x1, q2: x2}) for e in eqs]
    # The equations are linear in the accelerations: M(q) a + rest = 0.
    M = sp.Matrix(eqs).jacobian([a1, a2])
    rest = sp.Matrix(eqs).subs({a1: 0, a2: 0})
    args = (l1, l2, m1, m2, J1, J2, m, x1, x2, w1, w2, tau1, tau2, fx, fy)
    fM, frest = sp.lambdify(args, M.tolist(), "math"), sp.lambdify(args, rest.tolist(), "math")

    def accel(*values):
        (p, q), (r, s) = fM(*values)
        (b1,), (b2,) = frest(*values)
        det = p * s - q * r
        return ((-s * b1 + q * b2) / det, (r * b1 - p * b2) / det)

    return accel


def test_forward_dynamics_match_independent_lagrangian():
    f = _lagrangian_dynamics()
    for _ in range(30):
        arm = ArmParams(*(RNG.uniform(0.3, 1.0) for _ in range(2)), *(RNG.uniform(0.5, 3) for _ in range(2)),
                        *(RNG.uniform(0.01, 0.2) for _ in range(2)))
        m = RNG.uniform(0, 60)
        th1, th2, w1, w2 = random_state()
        if abs(math.sin(th2 - th1)) < 0.05:
            continue
        u = [RNG.uniform(-20, 20) for _ in range(4)]
        expect = f(arm.l1, arm.l2, arm.m1, arm.m2, arm.J1, arm.J2, m, th1, th2, w1, w2, *u)
        got = forward_dynamics(arm, m, th1, th2, w1, w2, *u)
        assert got == pytest.approx(expect, rel=1e-9, abs=1e-9)


def test_forward_dynamics_satisfy_eq6():
    """M_R q'' + D_R + m P_M(q'') = tau + J^T F_H with the q'' it returns."""
    arm = PAPER_ARM
    for _ in range(100):
        th1, th2, w1, w2 = random_state()
        m = RNG.uniform(10, 50)
        tau1, tau2, fx, fy = (RNG.uniform(-50, 50) for _ in range(4))
        a1, a2 = forward_dynamics(arm, m, th1, th2, w1, w2, tau1, tau2, fx, fy)
        m11, m12, m22 = mass_matrix(arm, th1, th2)
        d1, d2 = coriolis(arm, th1, th2, w1, w2)
        p1, p2 = load_terms(arm, th1, th2, w1, w2, a1, a2)
        j11, j12, j21, j22 = jacobian(arm, th1, th2)
        lhs = (m11 * a1 + m12 * a2 + d1 + m * p1, m12 * a1 + m22 * a2 + d2 + m * p2)
        rhs = (tau1 + j11 * fx + j21 * fy, tau2 + j12 * fx + j22 * fy)
        assert lhs == pytest.approx(rhs, rel=1e-10, abs=1e-9)


def test_kinetic_energy_conserved_free_motion_10s():
    plant = ArmPlant(mass_law=ConstantMass(25.0), q0=(0.4, 1.9), dq0=(1.5, -2.0))
    e0 = kinetic_energy(plant.arm, 25.0, *plant.state)
    h = 1e-4
    for k in range(100_000):
        plant.step(k * h, h, 0.0, 0.0, 0.0, 0.0)
    e1 = kinetic_energy(plant.arm, 25.0, *plant.state)
    assert abs(e1 - e0) / e0 < 1e-9


def test_forward_kinematics_paper_start():
    x, y = forward_kinematics(PAPER_ARM, math.pi / 6, 2 * math.pi / 3)
    assert (x, y) == pytest.approx((0.2196, 0.8196), abs=1e-4)


def test_controllers_arm_terms_invert_the_unloaded_arm_and_give_the_loads_acceleration():
    """C_lin (eq. 7) in plant.arm.make_arm_terms, the reference for the controller's step (next test): tau = M_R q''
    + D_R drives the unloaded arm at exactly q''; J and x'' = J q'' + J' q' match the tip's kinematics."""
    rng = np.random.default_rng(12)
    for _ in range(40):
        arm = ArmParams(*rng.uniform(0.3, 1.2, 2), *rng.uniform(0.5, 5.0, 2), *rng.uniform(0.01, 0.2, 2))
        th1, th2 = rng.uniform(-3, 3), rng.uniform(-3, 3)
        if abs(math.sin(th2 - th1)) < 0.1:
            continue
        w1, w2, tau1, tau2 = rng.uniform(-2, 2, 4)
        a1, a2 = forward_dynamics(arm, 0.0, th1, th2, w1, w2, tau1, tau2, 0.0, 0.0)
        sd, t1, t2, j11, j12, j21, j22, ax, ay = make_arm_terms(arm)(th1, th2, w1, w2, a1, a2)
        assert sd == pytest.approx(math.sin(th2 - th1), abs=1e-12)
        assert (t1, t2) == pytest.approx((tau1, tau2), rel=1e-9, abs=1e-9)
        assert (j11, j12, j21, j22) == pytest.approx(jacobian(arm, th1, th2), abs=1e-12)
        s = 1e-6  # x'' by a central difference of the tip's velocity along q, q', q''
        vp = tip_velocity(arm, th1 + s * w1, th2 + s * w2, w1 + s * a1, w2 + s * a2)
        vm = tip_velocity(arm, th1 - s * w1, th2 - s * w2, w1 - s * a1, w2 - s * a2)
        assert (ax, ay) == pytest.approx(((vp[0] - vm[0]) / (2 * s), (vp[1] - vm[1]) / (2 * s)), rel=1e-5, abs=1e-5)


def _rk4_reference(arm, mass, q, t, h, n, tau1, tau2, fx, fy):
    """n classical RK4 steps of forward_dynamics (the function the sympy Lagrangian checks) over [t, t + h]."""
    def f(s, y):
        return (y[2], y[3], *forward_dynamics(arm, mass(s), *y, tau1, tau2, fx, fy))

    dt = h / n
    y = list(q)
    for i in range(n):
        s = t + i * dt
        k1 = f(s, y)
        k2 = f(s + dt / 2, [a + dt / 2 * b for a, b in zip(y, k1)])
        k3 = f(s + dt / 2, [a + dt / 2 * b for a, b in zip(y, k2)])
        k4 = f(s + dt, [a + dt * b for a, b in zip(y, k3)])
        y = [a + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]
    return y


@pytest.mark.parametrize("substeps", [1, 3])
def test_plant_step_is_rk4_of_forward_dynamics(substeps):
    """The plant's written-out RK4 (its own copy of eq. 6 per stage, the pose's terms kept between steps, the mass
    reused across steps) is classical RK4 of forward_dynamics, to rounding, over a run of steps with changing
    inputs; its outputs are that state's, x, y, m(t + h) and F_arm = m x'' - F_H."""
    rng = np.random.default_rng(7)
    arm = ArmParams(0.5, 0.7, 1.5, 2.5, 0.05, 0.08)
    law = ExponentialMass(10.0, 40.0, 0.05)  # fast enough to matter within the run
    plant = ArmPlant(arm=arm, mass_law=law, q0=(0.4, 1.9), dq0=(1.5, -2.0), substeps=substeps)
    ref = [0.4, 1.9, 1.5, -2.0]
    h = 1e-3
    for k in range(200):
        t = k * h
        u = rng.uniform(-20, 20, 4).tolist()
        v0 = tip_velocity(arm, *ref)
        ref = _rk4_reference(arm, law, ref, t, h, substeps, *u)
        out = plant.step(t, h, *u)
        assert out[:4] == pytest.approx(ref, rel=1e-12, abs=1e-12)
        assert plant.state == out[:4]
        v1 = tip_velocity(arm, *out[:4])
        m = law(t + h / 2)
        assert out[4:6] == pytest.approx(forward_kinematics(arm, *ref[:2]), abs=1e-14)
        assert out[6] == law(t + h)
        assert out[7:] == pytest.approx((m * (v1[0] - v0[0]) / h - u[2], m * (v1[1] - v0[1]) / h - u[3]), rel=1e-9)


def test_plant_state_set_from_outside_renews_the_kept_pose():
    """Setting th1 .. dth2 (as controller.design.floquet does) or state: the next step starts from there."""
    a, b = ArmPlant(q0=(0.3, 1.7)), ArmPlant(q0=(0.9, 2.2))
    a.step(0.0, 1e-4, 1.0, -2.0, 3.0, 4.0)
    b.th1, b.th2, b.dth1, b.dth2 = a.state
    assert b.position() == a.position() and b.velocity() == a.velocity()
    assert b.step(1e-4, 1e-4, 0.5, 0.5, -1.0, 2.0)[:6] == a.step(1e-4, 1e-4, 0.5, 0.5, -1.0, 2.0)[:6]


@pytest.mark.parametrize("mode", [0, 1])
def test_controller_step_is_the_arm_terms_and_the_estimator(mode):
    """The controller's written-out step against make_arm_terms: tau = tau_lin(q, q', q''_k) + J^T F_R with the
    backward difference q''_k, and in each estimation step the chain integrates the load's x'' of make_arm_terms
    (eta_k - eta_{k-1} = h x'', F_hat = -K_1 x'' - K_0 eta_k)."""
    rng = np.random.default_rng(3)
    params = ControllerParams(mode=mode)
    c = EstimateScaleController(params)
    terms = make_arm_terms(params.arm)
    h = params.h
    prev = None
    integrated = 0
    for k in range(300):
        q1, q2 = 0.5 + 0.01 * rng.standard_normal(), 2.0 + 0.01 * rng.standard_normal()
        w = (0.01 + 2e-5 * rng.standard_normal(), -0.02 + 2e-5 * rng.standard_normal())
        a = (0.0, 0.0) if prev is None else ((w[0] - prev[0]) / h, (w[1] - prev[1]) / h)
        prev = w
        eta0 = (c.est_x.eta[0], c.est_y.eta[0])
        tau1, tau2, fhx, fhy, frx, fry, phase = c.step(k * h, q1, q2, *w)
        sd, t1, t2, j11, j12, j21, j22, ax, ay = terms(q1, q2, *w, *a)
        assert (tau1, tau2) == pytest.approx((t1 + j11 * frx + j21 * fry, t2 + j12 * frx + j22 * fry), rel=1e-12)
        if mode == 0:
            assert (fhx, fhy, frx, fry, phase) == (0.0, 0.0, 0.0, 0.0, 0)
            continue
        i = k % params.n_T
        if 0 < i <= params.n_T0:
            integrated += 1
            K0, K1 = params.gains
            assert (c.est_x.eta[0] - eta0[0], c.est_y.eta[0] - eta0[1]) == pytest.approx((h * ax, h * ay), rel=1e-9)
            if i < params.n_T0:
                assert (frx, fry) == pytest.approx((-K1 * ax - K0 * c.est_x.eta[0], -K1 * ay - K0 * c.est_y.eta[0]),
                                                   rel=1e-12)
        assert phase == (0 if i < params.n_T0 else 1)
    assert integrated == (3 * params.n_T0 if mode else 0)  # three cycles of windows
