"""The arm + load advanced over one macro step with its inputs held (zero-order hold).

Classical fourth-order Runge-Kutta with ``substeps`` equal internal steps per
macro step.  The state is (theta1, theta2, theta1', theta2'); the held inputs are
tau [N m] and F_H [N]; the mass law m(t) is evaluated at each stage's time.

After each step the plant also knows the force its arm exerted on the load over
that step, from its own true dynamics: the load obeys m(t) x'' = F_arm + F_H, so
the mean of F_arm over [t, t + h] is m(t + h/2) (x'(t + h) - x'(t)) / h - F_H
(``exerted``, [N]; exact to O(h^2 m')).  That is the force the person is helped
by; the controller's F_R is only what it commands in its nominal model.
"""

import math

from .arm import PAPER_ARM, forward_kinematics, make_dynamics, tip_velocity
from .faults import FAULT_DIVERGED
from .mass_laws import PAPER_MASS
from .validation import require_finite, require_integer

__all__ = ["ArmPlant", "PAPER_Q0", "PlantDiverged", "MAX_SUBSTEPS"]

MAX_SUBSTEPS = 1000  # Runge-Kutta steps per macro step: more only costs time (1 -> 2 moves the paper run 2.6e-14 m)

# Paper scenario initial angles (pi/6, 2 pi/3) [rad]: load at (0.2196, 0.8196) m.
PAPER_Q0 = (math.pi / 6.0, 2.0 * math.pi / 3.0)


class PlantDiverged(ArithmeticError):
    """The state became NaN or infinite."""

    fault = FAULT_DIVERGED


class ArmPlant:
    """Sampled plant: ``step(t, h, tau1, tau2, fx, fy)`` advances the state from t to t + h [s]."""

    def __init__(self, arm=PAPER_ARM, mass_law=PAPER_MASS, q0=PAPER_Q0, dq0=(0.0, 0.0), substeps=1):
        self.arm = arm
        self.mass_law = mass_law
        self.substeps = require_integer("substeps", substeps, 1, MAX_SUBSTEPS)
        self.q0 = (require_finite("q1_0", q0[0]), require_finite("q2_0", q0[1]))
        self.dq0 = (require_finite("dq1_0", dq0[0]), require_finite("dq2_0", dq0[1]))
        self.dynamics = make_dynamics(arm)
        # laws that offer a plain function (ExponentialMass) are called through it on every stage
        self.mass_function = mass_law.function() if hasattr(mass_law, "function") else mass_law
        self.reset()

    def reset(self):
        self.th1, self.th2 = self.q0
        self.dth1, self.dth2 = self.dq0
        self.v_tip = self.velocity()  # the load's velocity now [m/s]
        self.exerted = (0.0, 0.0)  # mean force of the arm on the load over the last step [N] (none yet)

    @property
    def state(self):
        return (self.th1, self.th2, self.dth1, self.dth2)

    def position(self):
        """Load position (x, y) [m]."""
        return forward_kinematics(self.arm, self.th1, self.th2)

    def velocity(self):
        """Load velocity (x', y') [m/s]."""
        return tip_velocity(self.arm, self.th1, self.th2, self.dth1, self.dth2)

    def mass(self, t):
        """Load mass m(t) [kg]."""
        return self.mass_law(t)

    def step(self, t, h, tau1, tau2, fx, fy):
        """Advance over [t, t + h] with tau [N m] and F_H [N] held; returns the new state."""
        q1, q2, w1, w2 = self.th1, self.th2, self.dth1, self.dth2
        n = self.substeps
        dt = h / n
        try:
            q1, q2, w1, w2 = self._rk4(t, dt, n, q1, q2, w1, w2, tau1, tau2, fx, fy)
        except (ValueError, OverflowError, ZeroDivisionError) as exc:  # sin(inf), exp overflow, singular inertia
            raise PlantDiverged(f"plant state diverged in the step at t = {t!r} s ({exc})") from None
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(w1) and math.isfinite(w2)):
            raise PlantDiverged(f"plant state is not finite after the step at t = {t!r} s")
        self.th1, self.th2, self.dth1, self.dth2 = q1, q2, w1, w2
        vx0, vy0 = self.v_tip
        self.v_tip = vx1, vy1 = tip_velocity(self.arm, q1, q2, w1, w2)
        m = self.mass_function(t + 0.5 * h)
        self.exerted = (m * (vx1 - vx0) / h - fx, m * (vy1 - vy0) / h - fy)  # F_arm = m x'' - F_H, step mean
        return (q1, q2, w1, w2)

    def _rk4(self, t, dt, n, q1, q2, w1, w2, tau1, tau2, fx, fy):
        mass_law, f = self.mass_function, self.dynamics
        half = 0.5 * dt
        for i in range(n):
            ts = t + i * dt
            m0 = mass_law(ts)
            mh = mass_law(ts + half)
            m1 = mass_law(ts + dt)
            a1, b1 = f(m0, q1, q2, w1, w2, tau1, tau2, fx, fy)
            q1b, q2b, w1b, w2b = q1 + half * w1, q2 + half * w2, w1 + half * a1, w2 + half * b1
            a2, b2 = f(mh, q1b, q2b, w1b, w2b, tau1, tau2, fx, fy)
            q1c, q2c, w1c, w2c = q1 + half * w1b, q2 + half * w2b, w1 + half * a2, w2 + half * b2
            a3, b3 = f(mh, q1c, q2c, w1c, w2c, tau1, tau2, fx, fy)
            q1d, q2d, w1d, w2d = q1 + dt * w1c, q2 + dt * w2c, w1 + dt * a3, w2 + dt * b3
            a4, b4 = f(m1, q1d, q2d, w1d, w2d, tau1, tau2, fx, fy)
            s = dt / 6.0
            q1 += s * (w1 + 2.0 * (w1b + w1c) + w1d)
            q2 += s * (w2 + 2.0 * (w2b + w2c) + w2d)
            w1 += s * (a1 + 2.0 * (a2 + a3) + a4)
            w2 += s * (b1 + 2.0 * (b2 + b3) + b4)
        return q1, q2, w1, w2
