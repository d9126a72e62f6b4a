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

The window's first samples (docs/stability.md, "The first sample of a window").  Samples 0 .. D^ of a window
show the amplification force (the backward difference q''_0 spans the step before the window); the chain does
not integrate them.  What the controller applies there is ``first_sample``: FIRST_SAMPLE_SKIP (0, the default)
applies only the frozen chain's -K_0 eta (the stale acceleration skipped); FIRST_SAMPLE_STALE (1) applies eq. 11
as written, -K_0 eta - K_1 x'' (p = 1; any p: -sum_{i<p} K_i eta^(i) - K_p x''), with the stale acceleration
that sample shows (the predictor's term added as for an integrated sample), as a literal reading of the paper does.

A step whose estimate or torque leaves the bounds derived from the parameters
(|F_hat| <= 10 F_H_max, |tau_i| <= 10 (l1 + l2)(1 + Psi) F_H_max) raises
ControllerFault: a diverging loop is an error, not silent numbers.
"""

import math
from dataclasses import dataclass, field

from ..plant.arm import PAPER_ARM, SINGULARITY_TOLERANCE, ArmParams, arm_constants, check_regular
from ..plant.errors import Error
from ..plant.faults import FAULT_DIVERGED, FAULT_INPUT
from ..plant.time_grid import MACRO_STEP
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
    "FIRST_SAMPLE_SKIP",
    "FIRST_SAMPLE_STALE",
    "ESTIMATE_BOUND_FACTOR",
    "ControllerFault",
]

MODE_BASELINE = 0  # compensation only, the paper's "H + LC"
MODE_ES = 1  # estimate/scale, the paper's "E/S"
FIRST_SAMPLE_SKIP = 0  # a window's first samples apply -K_0 eta only (the stale acceleration skipped)
FIRST_SAMPLE_STALE = 1  # they apply -K_0 eta - K_1 x'' with the stale x'' they show (a literal reading of the paper)
MAX_DELAY_STEPS = 4  # the largest host delay the controller can be told (the design tools judge stability)
ESTIMATE_BOUND_FACTOR = 10.0  # |F_hat| beyond this many times F_H_max is a fault


class ControllerFault(Error, ArithmeticError):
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
    F_H_max [N]: the largest human force, from which the fault bounds follow; first_sample: what a window's
    samples 0 .. D^ apply, FIRST_SAMPLE_SKIP (0) or FIRST_SAMPLE_STALE (1).
    """

    arm: ArmParams = PAPER_ARM
    gains: tuple = (1e5, -5.0)
    T: float = 0.01
    T0: float = 0.005
    Phi: float = 3.0
    M_min: float = 10.0
    M_max: float = 50.0
    h: float = MACRO_STEP
    mode: int = MODE_ES
    delay_steps: int = 0
    F_H_max: float = 100.0
    first_sample: int = FIRST_SAMPLE_SKIP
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
        object.__setattr__(self, "first_sample", require_integer("first_sample", self.first_sample, 0, 1))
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
    """``step(t, q1, q2, dq1, dq2)`` -> (tau1, tau2, F_hat_x, F_hat_y, F_R_x, F_R_y, phase).

    State: the estimators' chains (``est_x.eta``, ``est_y.eta``), the last sampled velocities ``prev_dq``
    (None before the first sample), the estimate held for amplification (``hold_x``, ``hold_y`` [N]) and
    the forces still in flight for the predictor (``sent_x``, ``sent_y`` [N]).
    """

    def __init__(self, params=ControllerParams(), t_start=0.0):
        self.params = params
        self.t_start = t_start
        self.est_x = IntegratorChainEstimator(params.gains, params.h)
        self.est_y = IntegratorChainEstimator(params.gains, params.h)
        self.retune(params)
        self.reset()

    def retune(self, params):
        """Take new parameters of the same schedule and gains (a tunable Phi changed: Psi and the bounds follow)."""
        self.params = params
        self.psi = params.Psi
        self.f_bound = params.estimate_bound
        self.tau_bound = params.torque_bound
        arm = params.arm
        m11, m22, k = arm_constants(arm)
        # bound once for step: the nominal arm (l1, l2; M11, M22, k of eq. 32), the sampling, the schedule,
        # K_0 (F_hat_H = K_0 eta) and K_1 if p = 1 (else None), Psi and the bounds, the first samples' convention
        gains = self.est_x.gains
        self.constants = (arm.l1, arm.l2, m11, m22, k, params.h, self.t_start, params.mode == MODE_BASELINE,
                          params.n_T, params.n_T0, params.delay_steps, params.M_min, gains[0],
                          gains[1] if len(gains) == 2 else None, self.psi, self.f_bound, self.tau_bound,
                          params.first_sample == FIRST_SAMPLE_STALE)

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
        (l1, l2, m11, m22, k, h, t_start, baseline, n_T, n_T0, D, M_min, K0, K1, psi, f_bound, tau_bound,
         stale) = self.constants
        if not math.isfinite(q1 + q2 + dq1 + dq2):  # a NaN or an infinity in any of them (or a huge sum)
            self._check_inputs(t, q1, q2, dq1, dq2)
        prev = self.prev_dq
        if prev is None:
            a1 = a2 = 0.0
        else:  # q''_k = (q'_k - q'_{k-1}) / h
            a1 = (dq1 - prev[0]) / h
            a2 = (dq2 - prev[1]) / h
        self.prev_dq = (dq1, dq2)
        # the nominal arm at the sampled pose: sd, cd = sin, cos(theta2 - theta1); J of eq. 35
        s1, c1, s2, c2 = math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2)
        sd, cd = s2 * c1 - c2 * s1, c2 * c1 + s2 * s1
        if -SINGULARITY_TOLERANCE < sd < SINGULARITY_TOLERANCE:  # det J = l1 l2 sd
            check_regular(self.params.arm, q1, q2)  # raises with the full message
        j11, j12, j21, j22 = -l1 * s1, -l2 * s2, l1 * c1, l2 * c2
        # C_lin (eq. 7): tau_lin = M_R q'' + D_R, M_R = [[M11, k cd], [k cd, M22]], D_R = k sd (-theta2'^2, theta1'^2)
        m12, ks, w1s, w2s = k * cd, k * sd, dq1 * dq1, dq2 * dq2
        tau1 = m11 * a1 + m12 * a2 - ks * w2s
        tau2 = m12 * a1 + m22 * a2 + ks * w1s
        if baseline:
            if not (-tau_bound <= tau1 <= tau_bound and -tau_bound <= tau2 <= tau_bound):  # NaN fails too
                self._check_torque(t, tau1, tau2)
            return tau1, tau2, 0.0, 0.0, 0.0, 0.0, 0
        est_x, est_y = self.est_x, self.est_y
        i = round((t - t_start) / h) % n_T  # the step's place in its cycle
        if i <= n_T0:
            integrate = i > D
            if integrate or stale:
                # eta^(p) := J^{-T} P_M = the load's acceleration x'' = J q'' + J' q' (eq. 34), with the
                # acceleration still to come from the forces in flight (zero for D^ = 0).
                ax = j11 * a1 + j12 * a2 - j21 * w1s - j22 * w2s
                ay = j21 * a1 + j22 * a2 + j11 * w1s + j12 * w2s
                if D:
                    ax += (self.sent_x[-1] - self.sent_x[0]) / M_min
                    ay += (self.sent_y[-1] - self.sent_y[0]) / M_min
            if integrate:
                # This sample shows the force commanded D^ + 1 steps ago, an estimation force: integrate it.
                if K1 is None:  # p > 1: the chains of eqs. 11-13
                    fx = est_x.update(ax)
                    fy = est_y.update(ay)
                else:  # p = 1 (the paper's), written out: eta_k = eta_{k-1} + h eta'_k, F_hat = -K_1 eta' - K_0 eta
                    eta_x, eta_y = est_x.eta, est_y.eta
                    ex, ey = eta_x[0] + h * ax, eta_y[0] + h * ay
                    eta_x[0], eta_y[0] = ex, ey
                    fx, fy = -K1 * ax - K0 * ex, -K1 * ay - K0 * ey
            elif stale:  # window start, first_sample = stale: eq. 11 with the stale x'', the chain frozen
                if K1 is None:
                    fx = est_x.force_stale(ax)
                    fy = est_y.force_stale(ay)
                else:
                    fx, fy = -K1 * ax - K0 * est_x.eta[0], -K1 * ay - K0 * est_y.eta[0]
            else:  # window start: the samples still show the amplification force; the chain stays frozen
                fx = est_x.force_frozen()
                fy = est_y.force_frozen()
            if i < n_T0:  # estimation (eq. 27): F_R = F_hat of eq. 11
                frx, fry = fx, fy
                fhx, fhy = K0 * est_x.eta[0], K0 * est_y.eta[0]  # F_hat_H = K_0 eta (the estimator's estimate)
                phase = 0
            else:  # the window's last sample is in: hold F_hat_H = K_0 eta for the amplification
                self.hold_x, self.hold_y = fhx, fhy = K0 * est_x.eta[0], K0 * est_y.eta[0]
                phase = 1
        else:
            fhx, fhy = self.hold_x, self.hold_y
            phase = 1
        if phase:  # amplification (eqs. 27, 31): F_R = Psi F_hat_H
            frx, fry = psi * fhx, psi * fhy
        if D:
            self.sent_x.append(frx)
            del self.sent_x[0]
            self.sent_y.append(fry)
            del self.sent_y[0]
        # tau = tau_lin + J^T F_R
        tau1 += j11 * frx + j21 * fry
        tau2 += j12 * frx + j22 * fry
        if not (-f_bound <= fhx <= f_bound and -f_bound <= fhy <= f_bound):
            which, value = ("F_hat_x", fhx) if not -f_bound <= fhx <= f_bound else ("F_hat_y", fhy)
            raise ControllerFault(f"estimate {which} = {value:.6g} N at t = {t!r} s is beyond the bound "
                                  f"{f_bound:g} N = {ESTIMATE_BOUND_FACTOR:g} F_H_max (estimator diverged)")
        if not (-tau_bound <= tau1 <= tau_bound and -tau_bound <= tau2 <= tau_bound):  # NaN fails too
            self._check_torque(t, tau1, tau2)
        return tau1, tau2, fhx, fhy, frx, fry, phase

    @staticmethod
    def _check_inputs(t, q1, q2, dq1, dq2):
        isfinite = math.isfinite
        if not (isfinite(q1) and isfinite(q2) and isfinite(dq1) and isfinite(dq2)):
            raise ControllerFault(f"non-finite input at t = {t!r} s: q = ({q1!r}, {q2!r}), dq = ({dq1!r}, {dq2!r})",
                                  FAULT_INPUT)

    def _check_torque(self, t, tau1, tau2):
        bound = self.tau_bound
        if not (-bound <= tau1 <= bound and -bound <= tau2 <= bound):  # NaN fails too
            which, value = ("tau1", tau1) if not -bound <= tau1 <= bound else ("tau2", tau2)
            raise ControllerFault(f"torque {which} = {value:.6g} N.m at t = {t!r} s is beyond the bound "
                                  f"{bound:g} N.m = {ESTIMATE_BOUND_FACTOR:g} F_H_max (1 + Psi)(l1 + l2) "
                                  "(controller diverged)")
