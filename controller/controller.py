"""The estimate/scale controller, sampled at the macro step h (DESIGN.md, timing semantics).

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
"""

import math
from dataclasses import dataclass, field

from plant.arm import PAPER_ARM, SINGULARITY_TOLERANCE, ArmParams, check_regular, mass_matrix
from plant.validation import (
    ParameterError,
    check_gains,
    check_schedule,
    require_integer,
)

from .estimator import IntegratorChainEstimator, psi

__all__ = ["ControllerParams", "EstimateScaleController", "MODE_BASELINE", "MODE_ES", "ControllerFault"]

MODE_BASELINE = 0  # compensation only, the paper's "H + LC"
MODE_ES = 1  # estimate/scale, the paper's "E/S"


class ControllerFault(ArithmeticError):
    """A step that cannot produce a valid output (NaN input or result)."""


@dataclass(frozen=True)
class ControllerParams:
    """Controller parameters (paper scenario defaults).

    arm: nominal arm model for C_lin and P_M, J; gains: K_0..K_p [N/m, N s/m, ...];
    T, T0 [s]: cycle and estimation window; Phi: wanted amplification; M_min,
    M_max [kg]: the mass range the gains must cover; h [s]: macro step; mode 0/1.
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
    n_T: int = field(init=False, repr=False, compare=False)
    n_T0: int = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        mode = require_integer("mode", self.mode, 0)
        if mode not in (MODE_BASELINE, MODE_ES):
            raise ParameterError("mode", self.mode, "0 (compensation only) or 1 (estimate/scale)")
        n_T, n_T0 = check_schedule(self.T, self.T0, self.Phi, self.h)
        gains = tuple(check_gains(self.gains, self.M_min, self.M_max))
        object.__setattr__(self, "mode", mode)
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


class EstimateScaleController:
    """``step(t, q1, q2, dq1, dq2)`` -> (tau1, tau2, F_hat_x, F_hat_y, F_R_x, F_R_y, phase)."""

    def __init__(self, params=ControllerParams(), t_start=0.0):
        self.params = params
        self.t_start = t_start
        self.psi = params.Psi
        self.est_x = IntegratorChainEstimator(params.gains, params.h)
        self.est_y = IntegratorChainEstimator(params.gains, params.h)
        arm = params.arm
        m11, _, m22 = mass_matrix(arm, 0.0, 0.0)
        self._arm = (arm.l1, arm.l2, 0.5 * arm.m2 * arm.l1 * arm.l2, m11, m22)
        self.reset()

    def reset(self):
        self.est_x.reset()
        self.est_y.reset()
        self.prev_dq = None
        self.hold_x = 0.0
        self.hold_y = 0.0

    def step_index(self, t):
        """k with t = t_start + k h (time is an integer count of macro steps)."""
        return int(round((t - self.t_start) / self.params.h))

    def step(self, t, q1, q2, dq1, dq2):
        P = self.params
        h = P.h
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(dq1) and math.isfinite(dq2)):
            raise ControllerFault(f"non-finite input at t = {t!r} s: q = ({q1!r}, {q2!r}), dq = ({dq1!r}, {dq2!r})")
        l1, l2, k_arm, m11, m22 = self._arm
        s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
        sd = s2 * c1 - c2 * s1  # sin(theta2 - theta1); det J = l1 l2 sd
        if -SINGULARITY_TOLERANCE < sd < SINGULARITY_TOLERANCE:
            check_regular(P.arm, q1, q2)  # raises with the full message
        cd = c2 * c1 + s2 * s1
        if self.prev_dq is None:
            ddq1 = ddq2 = 0.0
        else:
            ddq1 = (dq1 - self.prev_dq[0]) / h
            ddq2 = (dq2 - self.prev_dq[1]) / h
        self.prev_dq = (dq1, dq2)
        # C_lin, eq. 7: tau_lin = M_R q'' + D_R  (eqs. 32, 33, nominal arm)
        m12 = k_arm * cd
        w1s, w2s = dq1 * dq1, dq2 * dq2
        tau1 = m11 * ddq1 + m12 * ddq2 - k_arm * sd * w2s
        tau2 = m12 * ddq1 + m22 * ddq2 + k_arm * sd * w1s
        if P.mode == MODE_BASELINE:
            return tau1, tau2, 0.0, 0.0, 0.0, 0.0, 0
        # J of eq. 35
        j11, j12, j21, j22 = -l1 * s1, -l2 * s2, l1 * c1, l2 * c2
        k = self.step_index(t) % P.n_T
        if 0 < k <= P.n_T0:
            # The acceleration sampled now was produced by the estimation force of the
            # previous step: integrate it.  eta^(p) := J^{-T} P_M = J q'' + J' q', the
            # load's acceleration (P_M = J^T x'', eq. 34).
            ax = j11 * ddq1 + j12 * ddq2 - l1 * c1 * w1s - l2 * c2 * w2s
            ay = j21 * ddq1 + j22 * ddq2 - l1 * s1 * w1s - l2 * s2 * w2s
            fx = self.est_x.update(ax)
            fy = self.est_y.update(ay)
        else:
            # Window start (the sample still shows the amplification force) or amplification: frozen.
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
        # tau = tau_lin + J^T F_R
        tau1 += j11 * frx + j21 * fry
        tau2 += j12 * frx + j22 * fry
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            raise ControllerFault(f"controller output is not finite at t = {t!r} s (estimator diverged)")
        return tau1, tau2, fhx, fhy, frx, fry, phase
