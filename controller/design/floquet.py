"""Full-cycle (Floquet / monodromy) stability of comanip's sampled closed loop (``comanip design floquet``).

What is analysed
----------------
The COMPLETE sampled-data loop that comanip's in-process closed loop
(``comanip.orchestrator.cosim.closed_loop.simulate_closed_loop``) runs, linearised about a pose at rest
with a constant load m [kg] -- not only the estimation loop (``sampling``, ``comanip design sample``):

* the arm + load (plant/integrator.py ``ArmPlant``: RK4 over each macro step h with its
  inputs held; eq. 6 with eqs. 32-35);
* the human (plant/human.py ``HumanOperator``: F_H = sat(H(s)(x_d - x)),
  H(s) = K (T_z s + 1)/(T_p s + 1) = 500 (1 + s)/(0.1 s + 1), +-F_max = 100 N) with its
  target x_d held at the pose, so that the equilibrium has F_H = 0 and is a fixed point of
  the cycle map (the saturation is then inactive: the linearisation does not see it);
* the controller (controller/controller.py ``EstimateScaleController``): C_lin of eq. 7 on
  its nominal arm (= s x the plant's l1 l2 m1 m2 J1 J2), the backward-difference
  acceleration q''_k = (q'_k - q'_{k-1})/h, the integrator chain of eqs. 11-13 (gains
  K_0..K_p, any p), the estimate/apply switching of eq. 27 (estimation for T0 = N_T0 h,
  amplification F_R = Psi F_hat for T - T0, Psi = (Phi T + T0)/(T - T0) of eq. 31), and the
  host-delay compensation D^ (``delay_steps``: skips the samples 0..D^ of a window, Smith
  predictor a^_k = a_k + (F_{k-1} - F_{k-1-D^})/M_min); what those samples apply,
  ``Controller.first_sample`` (0 skip: -K_0 eta; 1 stale: -K_0 eta - K_1 x'' with their stale x''),
  is the controller's own code, so the monodromy's rows at the window's first samples follow it;
* the host delay D exactly as simulate_closed_loop composes it: D = 0 Gauss-Seidel,
  D = 1 Jacobi (the human's AND the controller's outputs reach the plant one step late),
  D >= 2 Jacobi + ``extra_delay`` = D - 1 (only the controller's outputs later still).

The loop is T-periodic (N_T = T/h macro steps per cycle).  Its cycle map
x_{c+1} = P(x_c) (x at phase 0 of the controller's cycle) has, at the fixed point x*, the
monodromy matrix Phi_T = dP/dx(x*) = A_{N_T-1} ... A_1 A_0 (A_k the one-step Jacobians).
The loop is (locally, exponentially) stable iff the spectral radius of Phi_T is < 1.

How it is computed
------------------
Numerically, from the project's OWN one-step maps: :class:`CycleLoop` builds the plant,
the human and the controller with the project's factories (``make_plant``, ``make_human``,
``make_controller``), exposes every part's internal state as one vector (:meth:`CycleLoop.layout`
lists it, with units and which entries are live state), and steps them exactly as the body of
simulate_closed_loop's loop does (tests/test_design_floquet.py checks the rows bit for bit against
simulate_closed_loop's: the two loops must stay the same; simulate_closed_loop keeps its own, inlined,
for speed).  The components' attributes read and written here are their state (``CycleLoop.layout``).
:func:`monodromy` perturbs each state component by +-eps (central differences) at phase 0, runs one
cycle (N_T = 100 steps) and differences.  States are scaled
(:meth:`CycleLoop.layout`: a unit of each scaled state is ~1 N of force-equivalent effect), so
eps is dimensionless and the matrix is well balanced; eigenvalues do not depend on the scaling.

Units: SI throughout (rad, rad/s, m, m/s, N, N m, kg, s).
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ...plant.arm import forward_kinematics
from ...plant.integrator import PAPER_Q0
from ...plant.parameters import ARM_PARAMETERS, HUMAN_PARAMETERS, PLANT_PARAMETERS, make_arm, make_human, make_plant
from ...plant.time_grid import MACRO_STEP
from ..controller import ControllerFault
from ..interface import CONTROLLER_OUTPUTS
from ..parameters import make_controller, split_parameters

__all__ = ["LoopSpec", "CycleLoop", "Monodromy", "Boundary", "target_pose", "inverse_kinematics", "scheme_for_delay",
           "monodromy", "one_step_jacobians", "spectral_radius", "radius_scan", "mass_boundary", "boundary"]

_STABLE = 1.0  # a spectral radius below this is stable
N_CON = len(CONTROLLER_OUTPUTS)  # 7 controller outputs: tau1, tau2, F_hat_x, F_hat_y, F_R_x, F_R_y, phase


# ----------------------------------------------------------------------------- poses


def _eta_unit(i, p):
    """Unit of eta^(i) for a chain of p integrators (eta^(p) is the load's acceleration, m/s^2)."""
    e = 2 - (p - i)  # m s^-e
    return "m" if e == 0 else ("m/s" if e == 1 else f"m/s^{e}" if e > 0 else f"m s^{-e}")


def inverse_kinematics(x, y, l1=0.6, l2=0.6, elbow_sign=1.0):
    """Absolute angles (theta1, theta2) [rad] that put the load at (x, y) [m].

    elbow_sign: sign of sin(theta2 - theta1) (+1 for the paper's pose, theta2 - theta1 = pi/2).
    """
    r2 = x * x + y * y
    c = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not -1.0 < c < 1.0:
        raise ValueError(f"({x}, {y}) m is out of the arm's reach or on its boundary")
    delta = elbow_sign * math.acos(c)  # theta2 - theta1
    th1 = math.atan2(y, x) - math.atan2(l2 * math.sin(delta), l1 + l2 * math.cos(delta))
    return th1, th1 + delta


def target_pose(parameters=None):
    """The paper scenario's final pose [rad]: the load at its start + (dx_d, dy_d) = (0.2, -0.2) m, same elbow."""
    p = split_parameters(parameters)
    v = {k: s[0] for k, s in PLANT_PARAMETERS.items()} | p["Plant"]
    hv = {k: s[0] for k, s in HUMAN_PARAMETERS.items()} | p["Human"]
    arm = make_arm(v)
    q0 = (v["q1_0"], v["q2_0"])
    x0, y0 = forward_kinematics(arm, *q0)
    sign = 1.0 if math.sin(q0[1] - q0[0]) > 0 else -1.0
    return inverse_kinematics(x0 + hv["dx_d"], y0 + hv["dy_d"], arm.l1, arm.l2, sign)


def _pose(pose, parameters=None):
    if pose is None or pose == "target":
        return target_pose(parameters)
    if pose == "initial":
        p = split_parameters(parameters)["Plant"]
        return (p.get("q1_0", PAPER_Q0[0]), p.get("q2_0", PAPER_Q0[1]))
    return (float(pose[0]), float(pose[1]))


def scheme_for_delay(D):
    """(scheme, extra_delay) of simulate_closed_loop for a host delay D [macro steps]."""
    D = int(D)
    if D < 0:
        raise ValueError(f"host delay D must be >= 0, not {D}")
    return ("gauss-seidel", 0) if D == 0 else ("jacobi", D - 1)


# ----------------------------------------------------------------------------- the loop, one step at a time


@dataclass(frozen=True)
class LoopSpec:
    """One operating point of the sampled closed loop.

    m: constant load mass [kg]; D: host delay [macro steps] (0 Gauss-Seidel, 1 Jacobi, 2 Jacobi +
    extra_delay 1); D_hat: Controller.delay_steps (the compensation); s: nominal-model error factor
    (the controller's l1 l2 m1 m2 J1 J2 = s x the plant's); pose: (theta1, theta2) [rad], 'target'
    (default: the paper's final pose) or 'initial' (q0 = (pi/6, 2 pi/3)); h: macro step [s];
    parameters: further flat {'Component.name': value} (e.g. Controller.p, Controller.K_i,
    Controller.T0, Human.K); Controller.l*/m*/J* given there override s; a Controller.h there must
    equal h (ValueError otherwise).
    """

    m: float
    D: int = 0
    D_hat: int = 0
    s: float = 1.0
    pose: object = "target"
    h: float = MACRO_STEP
    parameters: dict = field(default_factory=dict)

    def __post_init__(self):
        ch = self.parameters.get("Controller.h")
        if ch is not None and float(ch) != float(self.h):  # one controller sample per macro step, as in the runs
            raise ValueError(f"Controller.h = {float(ch):g} s differs from the macro step h = {float(self.h):g} s: "
                             "the analysis has the controller sample once per macro step (give h = Controller.h)")

    def flat_parameters(self):
        """The flat parameter dict for the project's factories: constant mass, pose, delay_steps, s-scaled arm."""
        p = split_parameters(self.parameters)
        plant_arm = {k: p["Plant"].get(k, ARM_PARAMETERS[k][0]) for k in ARM_PARAMETERS}
        q = _pose(self.pose, self.parameters)
        out = {f"Plant.{k}": v for k, v in p["Plant"].items()}
        out.update({"Plant.m_law": 0, "Plant.m_final": float(self.m), "Plant.m_delta": 0.0, "Plant.q1_0": q[0],
                    "Plant.q2_0": q[1]})  # a constant load whatever law the parameters select
        out.update({f"Human.{k}": v for k, v in p["Human"].items()})
        out.update({"Human.dx_d": 0.0, "Human.dy_d": 0.0})  # target held at the pose (zero force at rest)
        out.update({f"Controller.{k}": self.s * plant_arm[k] for k in ARM_PARAMETERS})
        out.update({f"Controller.{k}": v for k, v in p["Controller"].items()})
        out["Controller.delay_steps"] = int(self.D_hat)
        out["Controller.h"] = self.h
        return out


class CycleLoop:
    """simulate_closed_loop's plant + human + controller + delay line, stepped one macro step at a time.

    The objects are the project's own (make_plant, make_human, make_controller) and :meth:`step` is the
    body of simulate_closed_loop's loop, line for line.  :meth:`get_state` / :meth:`set_state` read and
    write every part's internal state as one vector (:meth:`layout`).
    """

    def __init__(self, spec, fresh=False, flat=None):
        """fresh=True: the objects as simulate_closed_loop starts them (the replica test)."""
        self.spec = spec
        flat = spec.flat_parameters() if flat is None else flat
        p = split_parameters(flat)
        self.h = spec.h
        self.scheme, self.extra_delay = scheme_for_delay(spec.D)
        self.jacobi = self.scheme == "jacobi"
        self.plant = make_plant(p["Plant"])
        self.human = make_human(p["Human"], h=self.h)
        self.ctrl = make_controller(p["Controller"])
        cp = self.ctrl.params
        self.n_T, self.n_T0, self.p = cp.n_T, cp.n_T0, cp.p
        self.mass = self.plant.mass_law
        x0, y0 = forward_kinematics(self.plant.arm, *self.plant.state[:2])
        # the held outputs (Jacobi: state) and the controller's outputs in flight (extra_delay: state)
        self.hum = (0.0, 0.0, x0, y0)
        self.con = (0.0,) * N_CON
        self.t_mass = 0.0
        if not fresh:  # the equilibrium: at rest at the pose, the human's target there, all memories zero
            self.human.origin = (x0, y0)  # x_d(t) = origin (dx_d = dy_d = 0): zero error, zero force
            self.ctrl.prev_dq = (0.0, 0.0)  # the arm was at rest before: q''_k = 0
            self.con = (0.0,) * (N_CON - 1) + (1.0,)  # the outputs of a cycle's last step: phase 1
        self.in_flight = [self.con] * self.extra_delay
        self._layout = self._build_layout()

    # ------------------------------------------------------------------ the state vector

    def _build_layout(self):
        """[(name, unit, scale, live)]: every internal state of every part at the start of a macro step.

        scale: the size of one unit of the scaled state (about 1 N of force-equivalent effect).
        live (a priori): False for entries that do not act on the loop over a cycle that starts at phase 0:
        overwritten before they are read (zero columns of the monodromy: eigenvalues 0), or, for D^ = 0,
        the predictor's memory, never read nor written (identity columns: eigenvalues 1 that no signal
        sees).  :attr:`Monodromy.live` finds the live set from the matrix itself; the two must agree.
        """
        P = self.ctrl.params
        K = P.gains
        L = []
        for name in ("th1", "th2"):
            L.append((f"plant.{name}", "rad", 1e-4, True))  # 1e-4 rad ~ 0.06 mm at the tip ~ 0.3 N through H's D
        for name in ("dth1", "dth2"):
            L.append((f"plant.{name}", "rad/s", 1e-5, True))  # ~ 1 N on 10 kg for one step h, at 0.6 m
        for name in ("zx", "zy"):
            L.append((f"human.{name}", "N", 1.0, True))  # the lag state of H = D + (K - D)/(T_p s + 1)
        for axis in "xy":
            for i in range(self.p):
                sc = 1.0 / K[i] if K[i] > 0 else 1e-5  # eta^(i): K_i eta^(i) is a force
                L.append((f"ctrl.est_{axis}.eta[{i}]", _eta_unit(i, self.p), sc, True))
        for j in (1, 2):
            L.append((f"ctrl.prev_dq[{j - 1}]", "rad/s", 1e-5, True))  # q'_{k-1}: the backward difference's memory
        for axis in "xy":
            L.append((f"ctrl.hold_{axis}", "N", 1.0, False))  # written at step N_T0 before it is read
        n_sent = len(self.ctrl.sent_x)
        for axis in "xy":
            for j in range(n_sent):  # F_R at steps k-1-D^ .. k-1: read from step D^+1, by then this cycle's
                L.append((f"ctrl.sent_{axis}[{j}]", "N", 1.0, False))  # own (D^ = 0: never read nor written)
        con_units = [(n, u) for n, (u, _) in CONTROLLER_OUTPUTS.items()]
        con_scale = {"N.m": 1.0, "N": 1.0, "1": 1.0}
        if self.jacobi:
            for n, u, sc, live in (("F_H_x", "N", 1.0, True), ("F_H_y", "N", 1.0, True),
                                   ("x_d", "m", 1e-4, False), ("y_d", "m", 1e-4, False)):
                L.append((f"loop.hum.{n}", u, sc, live))  # the human's output held over the next step
            for n, u in con_units:
                L.append((f"loop.con.{n}", u, con_scale[u], n in ("tau1", "tau2")))
        for j in range(self.extra_delay):
            for n, u in con_units:
                L.append((f"loop.in_flight[{j}].{n}", u, con_scale[u], n in ("tau1", "tau2")))
        return L

    def layout(self):
        return list(self._layout)

    def scales(self):
        return np.array([s for _, _, s, _ in self._layout])

    def get_state(self):
        pl, hu, c = self.plant, self.human, self.ctrl
        x = [pl.th1, pl.th2, pl.dth1, pl.dth2, hu.zx, hu.zy, *c.est_x.eta, *c.est_y.eta, *c.prev_dq,
             c.hold_x, c.hold_y, *c.sent_x, *c.sent_y]
        if self.jacobi:
            x += list(self.hum) + list(self.con)
        for con in self.in_flight:
            x += list(con)
        return np.array(x, dtype=float)

    def set_state(self, x):
        x = [float(v) for v in x]
        pl, hu, c = self.plant, self.human, self.ctrl
        pl.th1, pl.th2, pl.dth1, pl.dth2, hu.zx, hu.zy = x[:6]
        i, p = 6, self.p
        c.est_x.eta = x[i:i + p]
        c.est_y.eta = x[i + p:i + 2 * p]
        i += 2 * p
        c.prev_dq = (x[i], x[i + 1])
        c.hold_x, c.hold_y = x[i + 2], x[i + 3]
        i += 4
        n = len(c.sent_x)
        c.sent_x, c.sent_y = x[i:i + n], x[i + n:i + 2 * n]
        i += 2 * n
        if self.jacobi:
            self.hum, self.con = tuple(x[i:i + 4]), tuple(x[i + 4:i + 4 + N_CON])
            i += 4 + N_CON
        self.in_flight = [tuple(x[i + j * N_CON:i + (j + 1) * N_CON]) for j in range(self.extra_delay)]
        i += self.extra_delay * N_CON
        assert i == len(x) == len(self._layout)

    # ------------------------------------------------------------------ one macro step (simulate_closed_loop's body)

    def plant_out(self):
        # the loop's po: the plant's outputs at t_k (its state may have been set since its last step)
        return self.plant.outputs(self.t_mass)

    def step(self, k):
        """Macro step k (t = k h): sample, human, controller, delay line, plant.  Returns the result row."""
        h = self.h
        t = k * h
        po = self.plant_out()
        new_hum = self.human.step(t, po[4], po[5])
        new_con = self.ctrl.step(t, po[0], po[1], po[2], po[3])
        if self.extra_delay:
            self.in_flight.append(new_con)
            new_con = self.in_flight.pop(0)
        if not self.jacobi:
            self.hum, self.con = new_hum, new_con
        row = (t,) + po + self.hum + self.con
        self.plant.step(t, h, self.con[0], self.con[1], self.hum[0], self.hum[1])
        self.t_mass = t + h
        if self.jacobi:
            self.hum, self.con = new_hum, new_con
        return row

    def run_cycle(self, x, cycle=0):
        """The cycle map P: the state at phase 0 of cycle ``cycle`` -> the state at phase 0 of the next."""
        self.set_state(x)
        k0 = cycle * self.n_T
        for k in range(k0, k0 + self.n_T):
            self.step(k)
        return self.get_state()

    def run_step(self, x, k):
        """The one-step map at macro step k (phase k mod N_T)."""
        self.set_state(x)
        self.step(k)
        return self.get_state()


# ----------------------------------------------------------------------------- monodromy


def _jacobian(f, x0, S, eps):
    """Central-difference Jacobian of f at x0 in scaled coordinates (x = x0 + S * xi): S^-1 (df/dx) S."""
    n = len(x0)
    J = np.empty((n, n))
    for j in range(n):
        d = np.zeros(n)
        d[j] = eps * S[j]
        J[:, j] = (f(x0 + d) - f(x0 - d)) / (2.0 * eps * S)
    return J


@dataclass
class Monodromy:
    """The monodromy matrix (scaled coordinates) and what was checked.

    matrix: S^-1 Phi_T S (S = diag(scales)); names, units, scales: the state layout; live_a_priori:
    the layout's reasoning (which entries are read before being overwritten in a cycle);
    fixed_point_residual: max |P(x*) - x*| / S (0: x* is a fixed point); seconds: wall time.
    """

    spec: LoopSpec
    matrix: np.ndarray
    names: list
    units: list
    scales: np.ndarray
    live_a_priori: list
    eps: float
    fixed_point_residual: float
    seconds: float
    method: str = "cycle"

    @property
    def live(self):
        """States that act on the plant's state (th, dth) within a cycle, through any chain of entries of Phi_T.

        The others act only on each other (Phi_T[live, dead] = 0): they are dead memories, overwritten
        before they are read (zero columns) or never used (D^ = 0: the predictor's memory is carried
        unchanged, an eigenvalue 1 that no physical signal sees).  Their eigenvalues are left out.
        """
        A = self.matrix != 0.0
        live = np.zeros(len(self.names), bool)
        live[:4] = True  # plant.th1, th2, dth1, dth2
        while True:
            grown = live | A[live].any(axis=0)
            if (grown == live).all():
                return live
            live = grown

    @property
    def live_matrix(self):
        lv = self.live
        return self.matrix[np.ix_(lv, lv)]

    @property
    def eigenvalues(self):
        """Floquet multipliers of the live states, largest modulus first."""
        ev = np.linalg.eigvals(self.live_matrix)
        return ev[np.argsort(-np.abs(ev))]

    @property
    def spectral_radius(self):
        return float(np.abs(self.eigenvalues).max())

    def unscaled(self):
        """Phi_T in SI units: S M S^-1."""
        return self.matrix * self.scales[:, None] / self.scales[None, :]

    def dead(self):
        """Names of the states left out (see :attr:`live`)."""
        return [n for n, lv in zip(self.names, self.live) if not lv]


def monodromy(spec, eps=1e-3, method="auto", max_excursion=1.0):
    """Phi_T of ``spec`` at the fixed point x* (scaled coordinates; eps in scaled units, ~N).

    method 'cycle': perturb each state by +-eps at phase 0, run one cycle (N_T steps) of the
    project's step functions, difference (central).  'product': the same for each of the N_T
    one-step maps, Phi_T = A_{N_T-1} ... A_0.  'auto' (default): 'cycle', unless a perturbation
    grows beyond ``max_excursion`` scaled units (~N) within the cycle -- a strongly unstable loop
    leaves the linear range (the human saturates at 100 N, the controller faults at 1000 N) --
    or the run faults; then 'product', whose perturbations live one step only.
    """
    loop = CycleLoop(spec)
    x0 = loop.get_state()
    S = loop.scales()
    L = loop.layout()
    t0 = time.perf_counter()
    residual = float(np.abs((loop.run_cycle(x0) - x0) / S).max())
    M, used = None, method
    if method in ("cycle", "auto"):
        try:
            M = _jacobian(loop.run_cycle, x0, S, eps)
        except (ControllerFault, ArithmeticError, ValueError):  # ControllerFault, PlantDiverged, math domain
            if method == "cycle":
                raise
        if method == "auto" and (M is None or np.abs(M).max() * eps > max_excursion):
            M, used = None, "product"
        elif M is not None:
            used = "cycle"
    if M is None:
        M = np.eye(len(x0))
        for k in range(loop.n_T):
            M = _jacobian(lambda x, k=k: loop.run_step(x, k), x0, S, eps) @ M
    dt = time.perf_counter() - t0
    out = Monodromy(spec, M, [n for n, *_ in L], [u for _, u, *_ in L], S, [lv for *_, lv in L], eps, residual, dt)
    out.method = used
    return out


def one_step_jacobians(spec, eps=1e-3):
    """[A_0 .. A_{N_T-1}] (scaled coordinates): the Jacobians of the one-step maps at phases 0 .. N_T-1."""
    loop = CycleLoop(spec)
    x0 = loop.get_state()
    S = loop.scales()
    return [_jacobian(lambda x, k=k: loop.run_step(x, k), x0, S, eps) for k in range(loop.n_T)]


def spectral_radius(spec, eps=1e-3, method="auto"):
    """max |eig(Phi_T)| over the live states; < 1: the sampled closed loop is stable at ``spec`` (to first order)."""
    return monodromy(spec, eps, method).spectral_radius


# ----------------------------------------------------------------------------- mass boundary


def _with_mass(spec, m):
    return LoopSpec(m=float(m), D=spec.D, D_hat=spec.D_hat, s=spec.s, pose=spec.pose, h=spec.h,
                    parameters=spec.parameters)


def radius_scan(spec, masses, eps=1e-3):
    """[spectral radius at each mass] for ``spec`` with m replaced [kg]."""
    return [spectral_radius(_with_mass(spec, m), eps) for m in masses]


@dataclass
class Boundary:
    """Stability over a mass range [kg] (constant load).

    verdict: 'stable over the range', 'unstable over the range' or 'boundary';
    boundary: the lightest mass m_b with every mass in [m_b, m_hi] stable (None if m_hi is unstable;
      m_lo if stable over the range) -- the boundary of the top stable interval;
    lightest_stable: the lightest stable mass anywhere in the range (differs if not monotone);
    crossings: [(m, 'stabilises' | 'destabilises')] with increasing m; stable_intervals: [[a, b]];
    grid: [[m, radius]]; seconds, n_monodromies: cost.
    """

    m_lo: float
    m_hi: float
    verdict: str
    boundary: float
    lightest_stable: float
    crossings: list
    stable_intervals: list
    grid: list
    seconds: float
    n_monodromies: int
    monotone: bool = True

    def to_dict(self):
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def mass_boundary(radius_of_mass, m_lo=1.0, m_hi=60.0, n_grid=119, tol=1e-3):
    """Scan ``radius_of_mass(m)`` on an even grid over [m_lo, m_hi] [kg], bisect every crossing of 1 to ``tol`` kg.

    Stability need not be monotone in m: every crossing found on the grid is bisected (crossings
    closer together than the grid spacing, (m_hi - m_lo)/(n_grid - 1), can be missed).
    """
    t0 = time.perf_counter()
    masses = np.linspace(m_lo, m_hi, int(n_grid))
    radii = [radius_of_mass(float(m)) for m in masses]
    count = len(masses)
    stable = [r < _STABLE for r in radii]
    crossings = []
    for a, b, sa, sb in zip(masses[:-1], masses[1:], stable[:-1], stable[1:]):
        if sa == sb:
            continue
        lo, hi = float(a), float(b)  # lo has stability sa, hi has sb
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            count += 1
            if (radius_of_mass(mid) < _STABLE) == sa:
                lo = mid
            else:
                hi = mid
        crossings.append((hi if sb else lo, "stabilises" if sb else "destabilises"))  # the stable side
    intervals, start = [], (float(m_lo) if stable[0] else None)
    for m, kind in crossings:
        if kind == "stabilises":
            start = m
        else:
            intervals.append([start, m])
            start = None
    if start is not None:
        intervals.append([start, float(m_hi)])
    if all(stable):
        verdict, b = "stable over the range", float(m_lo)
    elif not any(stable):
        verdict, b = "unstable over the range", None
    else:
        verdict = "boundary"
        b = intervals[-1][0] if stable[-1] else None
    lightest = intervals[0][0] if intervals else None
    return Boundary(float(m_lo), float(m_hi), verdict, b, lightest, crossings, intervals,
                    [[float(m), float(r)] for m, r in zip(masses, radii)], time.perf_counter() - t0, count,
                    monotone=len(crossings) <= 1)


def boundary(spec, m_lo=1.0, m_hi=60.0, n_grid=119, tol=1e-3, eps=1e-3):
    """The full-cycle stability boundary in the constant load mass m [kg] of ``spec`` (m itself ignored)."""
    return mass_boundary(lambda m: spectral_radius(_with_mass(spec, m), eps), m_lo, m_hi, n_grid, tol)
