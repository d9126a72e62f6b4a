"""The estimate/scale controller, sampled at the macro step h (docs/design.md, timing contract).

At each communication point t_k = k h it samples q, q' and computes, held over
[t_k, t_{k+1}):

* q''_k = (q'_k - q'_{k-1}) / h, the backward difference (q''_0 = 0: at rest before);
* tau_lin = M_R(q) q'' + D_R(q, q') with the *nominal* arm (eq. 7, C_lin);
* mode 1 (E/S), in each cycle of T = N_T steps:
  - estimation, steps 0 .. N_T0 - 1: eta^(p) = J^{-T} P_M(q'', q', q) drives the
    integrator chain, F_R = F_hat = -sum K_i eta^(i) (eqs. 11, 27);
  - amplification, the other steps: the chain is frozen, F_R = Psi F_hat_H held
    from the window's last step, Psi = (Phi T + T0)/(T - T0) (eqs. 27, 31);
* mode 0 (H + LC baseline): F_R = 0;
* tau = tau_lin + J^T F_R.

Host delay (docs/design.md, "Host delay").  A host that applies the controller's
output D macro steps later than a Gauss-Seidel master (Jacobi-like hosts: D = 1)
puts D more steps into the estimator's loop.  The parameter ``delay_steps`` = D^
tells the controller; it then

* integrates the window's samples from step D^ + 1 on: the sample at step k
  shows the force commanded at step k - 1 - D, so earlier samples still show the
  amplification force (D^ = 0 is the paper's scheme: samples 1 .. N_T0);
* adds to each integrated sample the acceleration that its forces still in
  flight will produce, predicted with the lightest load M_min:
  a^_k = a_k + (F_{k-1} - F_{k-1-D^}) / M_min  (a Smith predictor on the load).

With the paper's gains, delay_steps = 1 keeps the loop stable over [10, 50] kg
for host delays of 0, 1 and 2 steps (``comanip design sample --delay-steps``);
delay_steps = 0 is the paper's controller, stable only without host delay.

A step whose estimate or torque leaves the bounds derived from the parameters
(|F_hat| <= 10 F_H_max, |tau_i| <= 10 (l1 + l2)(1 + Psi) F_H_max) raises
ControllerFault: a diverging loop is an error, not silent numbers.
"""

import math
from dataclasses import dataclass, field

from ..plant.arm import PAPER_ARM, SINGULARITY_TOLERANCE, ArmParams, check_regular, make_arm_terms
from ..plant.faults import FAULT_DIVERGED, FAULT_INPUT
from ..plant.validation import (
    ParameterError,
    check_gains,
    check_schedule,
    require_integer,
    require_positive,
)
from .estimator import IntegratorChainEstimator, psi

__all__ = [
    "ControllerParams",
    "EstimateScaleController",
    "MODE_BASELINE",
    "MODE_ES",
    "MAX_DELAY_STEPS",
    "ESTIMATE_BOUND_FACTOR",
    "ControllerFault",
]

MODE_BASELINE = 0  # compensation only, the paper's "H + LC"
MODE_ES = 1  # estimate/scale, the paper's "E/S"
MAX_DELAY_STEPS = 4  # the largest host delay the controller can be told (the design tools judge stability)
ESTIMATE_BOUND_FACTOR = 10.0  # |F_hat| beyond this many times F_H_max is a fault


class ControllerFault(ArithmeticError):
    """A step that cannot produce a valid output: a result out of its bounds (``fault`` diverged), a NaN input."""

    def __init__(self, message, fault=FAULT_DIVERGED):
        super().__init__(message)
        self.fault = fault


@dataclass(frozen=True)
class ControllerParams:
    """Controller parameters (paper scenario defaults).

    arm: nominal arm model for C_lin and P_M, J; gains: K_0..K_p [N/m, N s/m, ...];
    T, T0 [s]: cycle and estimation window; Phi: wanted amplification; M_min,
    M_max [kg]: the mass range the gains must cover; h [s]: macro step; mode 0/1;
    delay_steps: the host's extra delay D^ in macro steps (0 .. MAX_DELAY_STEPS);
    F_H_max [N]: the largest human force, from which the fault bounds follow.
    """

    arm: ArmParams = PAPER_ARM
    gains: tuple = (1e5, -5.0)
    T: float = 0.01
    T0: float = 0.005
    Phi: float = 3.0
    M_min: float = 10.0
    M_max: float = 50.0
    h: float = 1e-4
    mode: int = MODE_ES
    delay_steps: int = 0
    F_H_max: float = 100.0
    n_T: int = field(init=False, repr=False, compare=False)
    n_T0: int = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.mode not in (MODE_BASELINE, MODE_ES) or isinstance(self.mode, bool):
            raise ParameterError("mode", self.mode, "0 (compensation only) or 1 (estimate/scale)")
        mode = int(self.mode)
        delay = require_integer("delay_steps", self.delay_steps, 0, MAX_DELAY_STEPS)
        n_T, n_T0 = check_schedule(self.T, self.T0, self.Phi, self.h)
        if delay >= n_T0:
            raise ParameterError("delay_steps", self.delay_steps,
                                 f"< T0 / h = {n_T0} (the window must keep samples to integrate)")
        gains = tuple(check_gains(self.gains, self.M_min, self.M_max))
        object.__setattr__(self, "mode", mode)
        object.__setattr__(self, "delay_steps", delay)
        object.__setattr__(self, "F_H_max", require_positive("F_H_max", self.F_H_max))
        object.__setattr__(self, "gains", gains)
        object.__setattr__(self, "n_T", n_T)
        object.__setattr__(self, "n_T0", n_T0)

    @property
    def p(self):
        return len(self.gains) - 1

    @property
    def Psi(self):
        """Eq. 31."""
        return psi(self.T, self.T0, self.Phi)

    @property
    def estimate_bound(self):
        """Largest plausible |F_hat| per axis [N]: ESTIMATE_BOUND_FACTOR * F_H_max."""
        return ESTIMATE_BOUND_FACTOR * self.F_H_max

    @property
    def torque_bound(self):
        """Largest plausible |tau_i| [N m]: the estimate bound times (1 + Psi) at the arm's reach l1 + l2."""
        return self.estimate_bound * (1.0 + self.Psi) * (self.arm.l1 + self.arm.l2)


class EstimateScaleController:
    """``step(t, q1, q2, dq1, dq2)`` -> (tau1, tau2, F_hat_x, F_hat_y, F_R_x, F_R_y, phase)."""

    def __init__(self, params=ControllerParams(), t_start=0.0):
        self.params = params
        self.t_start = t_start
        self.est_x = IntegratorChainEstimator(params.gains, params.h)
        self.est_y = IntegratorChainEstimator(params.gains, params.h)
        self.arm_terms = make_arm_terms(params.arm)
        self.retune(params)
        self.reset()

    def retune(self, params):
        """Take new parameters of the same schedule and gains (a tunable Phi changed: Psi and the bounds follow)."""
        self.params = params
        self.psi = params.Psi
        self.f_bound = params.estimate_bound
        self.tau_bound = params.torque_bound

    def reset(self):
        self.est_x.reset()
        self.est_y.reset()
        self.prev_dq = None
        self.hold_x = 0.0
        self.hold_y = 0.0
        n = self.params.delay_steps + 1
        self.sent_x = [0.0] * n  # F_R commanded at steps k-1-D^ .. k-1 (the predictor's forces in flight)
        self.sent_y = [0.0] * n

    def step_index(self, t):
        """k with t = t_start + k h (time is an integer count of macro steps)."""
        return int(round((t - self.t_start) / self.params.h))

    def step(self, t, q1, q2, dq1, dq2):
        P = self.params
        h = P.h
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(dq1) and math.isfinite(dq2)):
            raise ControllerFault(f"non-finite input at t = {t!r} s: q = ({q1!r}, {q2!r}), dq = ({dq1!r}, {dq2!r})",
                                  FAULT_INPUT)
        if self.prev_dq is None:
            ddq1 = ddq2 = 0.0
        else:
            ddq1 = (dq1 - self.prev_dq[0]) / h
            ddq2 = (dq2 - self.prev_dq[1]) / h
        self.prev_dq = (dq1, dq2)
        # C_lin (eq. 7), J (eq. 35) and the load's acceleration J q'' + J' q' (eq. 34), nominal arm
        sd, tau1, tau2, j11, j12, j21, j22, ax, ay = self.arm_terms(q1, q2, dq1, dq2, ddq1, ddq2)
        if -SINGULARITY_TOLERANCE < sd < SINGULARITY_TOLERANCE:
            check_regular(P.arm, q1, q2)  # raises with the full message
        if P.mode == MODE_BASELINE:
            self._check_torque(t, tau1, tau2)
            return tau1, tau2, 0.0, 0.0, 0.0, 0.0, 0
        D = P.delay_steps
        k = self.step_index(t) % P.n_T
        if D < k <= P.n_T0:
            # This sample shows the force commanded D^ + 1 steps ago, an estimation force: integrate
            # it (eta^(p) := J^{-T} P_M = the load's acceleration), with the acceleration still to
            # come from the forces in flight (zero for D^ = 0).
            if D:
                ax += (self.sent_x[-1] - self.sent_x[0]) / P.M_min
                ay += (self.sent_y[-1] - self.sent_y[0]) / P.M_min
            fx = self.est_x.update(ax)
            fy = self.est_y.update(ay)
        else:
            # Window start (the samples still show the amplification force) or amplification: frozen.
            fx = self.est_x.force_frozen()
            fy = self.est_y.force_frozen()
        if k < P.n_T0:
            frx, fry = fx, fy
            fhx, fhy = self.est_x.estimate, self.est_y.estimate
            phase = 0
        else:
            if k == P.n_T0:
                self.hold_x, self.hold_y = self.est_x.estimate, self.est_y.estimate
            fhx, fhy = self.hold_x, self.hold_y
            frx, fry = self.psi * fhx, self.psi * fhy
            phase = 1
        if D:
            self.sent_x.append(frx)
            del self.sent_x[0]
            self.sent_y.append(fry)
            del self.sent_y[0]
        # tau = tau_lin + J^T F_R
        tau1 += j11 * frx + j21 * fry
        tau2 += j12 * frx + j22 * fry
        bound = self.f_bound
        if not (-bound <= fhx <= bound and -bound <= fhy <= bound):
            which, value = ("F_hat_x", fhx) if not -bound <= fhx <= bound else ("F_hat_y", fhy)
            raise ControllerFault(f"estimate {which} = {value:.6g} N at t = {t!r} s is beyond the bound "
                                  f"{bound:g} N = {ESTIMATE_BOUND_FACTOR:g} F_H_max (estimator diverged)")
        self._check_torque(t, tau1, tau2)
        return tau1, tau2, fhx, fhy, frx, fry, phase

    def _check_torque(self, t, tau1, tau2):
        bound = self.tau_bound
        if not (-bound <= tau1 <= bound and -bound <= tau2 <= bound):  # NaN fails too
            which, value = ("tau1", tau1) if not -bound <= tau1 <= bound else ("tau2", tau2)
            raise ControllerFault(f"torque {which} = {value:.6g} N.m at t = {t!r} s is beyond the bound "
                                  f"{bound:g} N.m = {ESTIMATE_BOUND_FACTOR:g} F_H_max (1 + Psi)(l1 + l2) "
                                  "(controller diverged)")
