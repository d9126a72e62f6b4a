"""The arm + load advanced over one macro step with its inputs held (zero-order hold).

Classical fourth-order Runge-Kutta with ``substeps`` equal internal steps per
macro step.  The state is (theta1, theta2, theta1', theta2'); the held inputs are
tau [N m] and F_H [N]; the mass law m(t) is evaluated at each stage's time.

Each stage solves eq. 6 with P_M = J^T (J q'' + J' q') moved to the left
(``arm.make_dynamics`` is the same equation, one call per evaluation):

    A(q, m) q'' = b,   A = M_R + m J^T J = [[M11 + m l1^2, k_m cd], [k_m cd, M22 + m l2^2]],
    b = tau + J^T F_H + k_m sd (theta2'^2, -theta1'^2),   k_m = k + m l1 l2,

with sd, cd = sin, cos(theta2 - theta1) and M11, M22, k of eq. 32
(``arm.arm_constants``).  Written for the interpreter: the trigonometry of each
stage's pose once (the first stage's is the pose's, kept from the step before),
what depends on m only once per mass (the last stage's mass is the next step's
first when that step starts where this one ended), the arm's constants bound
once, J^T F_H from l_i F_H formed once per step, no calls but sin, cos and m(t).
tests/test_arm.py checks a step against classical RK4 on ``arm.forward_dynamics``
(itself checked against the sympy Lagrangian).

After each step the plant also knows the force its arm exerted on the load over
that step, from its own true dynamics: the load obeys m(t) x'' = F_arm + F_H, so
the mean of F_arm over [t, t + h] is m(t + h/2) (x'(t + h) - x'(t)) / h - F_H
(``exerted``, [N]; exact to O(h^2 m')).  That is the force the person is helped
by; the controller's F_R is only what it commands in its nominal model.
"""

import math

from .arm import PAPER_ARM, arm_constants
from .errors import Error
from .faults import FAULT_DIVERGED
from .mass_laws import PAPER_MASS
from .ranges import MAX_SUBSTEPS
from .validation import require, require_finite

__all__ = ["ArmPlant", "PAPER_Q0", "PlantDiverged", "MAX_SUBSTEPS"]


# Paper scenario initial angles (pi/6, 2 pi/3) [rad]: load at (0.2196, 0.8196) m.
PAPER_Q0 = (math.pi / 6.0, 2.0 * math.pi / 3.0)


class PlantDiverged(Error, ArithmeticError):
    """The state became NaN or infinite."""

    fault = FAULT_DIVERGED


class ArmPlant:
    """Sampled plant: ``step(t, h, tau1, tau2, fx, fy)`` advances the state from t to t + h [s].

    The state theta1, theta2 [rad], theta1', theta2' [rad/s] reads as ``th1``, ``th2``, ``dth1``,
    ``dth2`` (or ``state``); setting it (those attributes, ``state`` or :meth:`set_state`) also renews
    what the plant keeps of the pose for the next step: the sines and cosines of theta1, theta2, the
    load's position and velocity.
    """

    def __init__(self, arm=PAPER_ARM, mass_law=PAPER_MASS, q0=PAPER_Q0, dq0=(0.0, 0.0), substeps=1):
        self.arm = arm
        self.mass_law = mass_law
        self.substeps = require("Plant", "substeps", substeps)
        self.q0 = (require("Plant", "q1_0", q0[0]), require("Plant", "q2_0", q0[1]))
        self.dq0 = (require_finite("dq1_0", dq0[0]), require_finite("dq2_0", dq0[1]))
        l1, l2 = arm.l1, arm.l2
        m11, m22, k = arm_constants(arm)
        self.constants = (l1, l2, m11, m22, k, l1 * l1, l2 * l2, l1 * l2)  # bound once per step
        # laws that offer a plain function (ExponentialMass) are called through it on every stage
        self.mass_function = mass_law.function() if hasattr(mass_law, "function") else mass_law
        self.reset()

    def reset(self):
        self.set_state(*self.q0, *self.dq0)
        self._outputs = None  # the last step's outputs (none yet)

    @property
    def exerted(self):
        """The mean force of the arm on the load over the last step, F_load [N] ((0, 0) before the first)."""
        out = self._outputs
        return (0.0, 0.0) if out is None else out[7:9]

    def set_state(self, th1, th2, dth1, dth2):
        """Put the arm at q = (th1, th2) [rad], q' = (dth1, dth2) [rad/s]; the pose's terms follow."""
        l1, l2 = self.arm.l1, self.arm.l2
        s1, c1, s2, c2 = math.sin(th1), math.cos(th1), math.sin(th2), math.cos(th2)
        # q, q', the pose's sines and cosines, the load's position (x, y) and velocity x' = J q' (eq. 35)
        self._pose = (th1, th2, dth1, dth2, s1, c1, s2, c2, l1 * c1 + l2 * c2, l1 * s1 + l2 * s2,
                      -l1 * s1 * dth1 - l2 * s2 * dth2, l1 * c1 * dth1 + l2 * c2 * dth2)
        self._mass_next = None  # (t, A's mass terms a11, a22, k_m, a11 a22 at t) of the last stage, for the next step

    @property
    def state(self):
        """(theta1, theta2 [rad], theta1', theta2' [rad/s])."""
        return self._pose[:4]

    @state.setter
    def state(self, value):
        self.set_state(*value)

    def _component(i, doc):  # noqa: N805 - a property factory, used in the class body only
        def get(self):
            return self._pose[i]

        def put(self, value):
            x = list(self._pose[:4])
            x[i] = value
            self.set_state(*x)

        return property(get, put, doc=doc)

    th1 = _component(0, "theta1 [rad]")
    th2 = _component(1, "theta2 [rad]")
    dth1 = _component(2, "theta1' [rad/s]")
    dth2 = _component(3, "theta2' [rad/s]")
    del _component

    def position(self):
        """Load position (x, y) [m]."""
        return self._pose[8:10]

    def velocity(self):
        """Load velocity (x', y') [m/s]."""
        return self._pose[10:12]

    @property
    def v_tip(self):
        """Load velocity (x', y') [m/s]."""
        return self._pose[10:12]

    def mass(self, t):
        """Load mass m(t) [kg]."""
        return self.mass_law(t)

    def outputs(self, t):
        """The Plant's outputs now (``plant.interface.PLANT_OUTPUTS``' order), with the mass m(t) at t [s]."""
        q1, q2, w1, w2, _, _, _, _, x, y, _, _ = self._pose
        return (q1, q2, w1, w2, x, y, self.mass_function(t), *self.exerted)

    def step(self, t, h, tau1, tau2, fx, fy):
        """Advance over [t, t + h] [s] with tau [N m] and F_H [N] held (``substeps`` classical RK4 steps of eq. 6).

        Returns the Plant's outputs at t + h in ``PLANT_OUTPUTS``' order: q [rad], q' [rad/s], x, y [m],
        m(t + h) [kg] and the force the arm exerted on the load over the step, F_load [N].
        """
        sin, cos, mass = math.sin, math.cos, self.mass_function
        l1, l2, m11, m22, k, l11, l22, l12 = self.constants
        q1, q2, w1, w2, s1, c1, s2, c2, _, _, vx0, vy0 = self._pose  # the first stage's pose is the state's
        l1fx, l1fy = l1 * fx, l1 * fy  # J^T F_H = (l1 (c1 fy - s1 fx), l2 (c2 fy - s2 fx))
        l2fx, l2fy = l2 * fx, l2 * fy
        n = self.substeps
        dt = h / n
        half = 0.5 * dt
        sixth = dt / 6.0
        known = self._mass_next
        try:
            for i in range(n):
                ts = t + i * dt
                if i:
                    s1, c1 = sin(q1), cos(q1)
                    s2, c2 = sin(q2), cos(q2)
                # A's entries that depend on m only, a11 = M11 + m l1^2, a22 = M22 + m l2^2, k_m = k + m l1 l2,
                # and a11 a22 of det A = a11 a22 - (k_m cd)^2: at the stage times ts, ts + dt/2, ts + dt
                if known is not None and known[0] == ts:
                    _, a11, a22, km, p = known
                else:
                    m = mass(ts)
                    a11, a22, km = m11 + m * l11, m22 + m * l22, k + m * l12
                    p = a11 * a22
                m_mid = mass(ts + half)
                a11h, a22h, kmh = m11 + m_mid * l11, m22 + m_mid * l22, k + m_mid * l12
                ph = a11h * a22h
                m_end = mass(ts + dt)
                a11e, a22e, kme = m11 + m_end * l11, m22 + m_end * l22, k + m_end * l12
                pe = a11e * a22e

                # stage 1, at (q, q'); each stage: sd, cd = sin, cos(theta2 - theta1), a12 = k_m cd, b, q'' = A^-1 b
                sd, cd = s2 * c1 - c2 * s1, c2 * c1 + s2 * s1
                a12, ks = km * cd, km * sd
                b1 = tau1 + c1 * l1fy - s1 * l1fx + ks * w2 * w2
                b2 = tau2 + c2 * l2fy - s2 * l2fx - ks * w1 * w1
                inv = 1.0 / (p - a12 * a12)
                u1, v1 = (a22 * b1 - a12 * b2) * inv, (a11 * b2 - a12 * b1) * inv  # q'' at stage 1
                # stage 2, at (q, q') + dt/2 (q', q'')_1
                x1, x2 = q1 + half * w1, q2 + half * w2
                y1, y2 = w1 + half * u1, w2 + half * v1
                s1, c1 = sin(x1), cos(x1)
                s2, c2 = sin(x2), cos(x2)
                sd, cd = s2 * c1 - c2 * s1, c2 * c1 + s2 * s1
                a12, ks = kmh * cd, kmh * sd
                b1 = tau1 + c1 * l1fy - s1 * l1fx + ks * y2 * y2
                b2 = tau2 + c2 * l2fy - s2 * l2fx - ks * y1 * y1
                inv = 1.0 / (ph - a12 * a12)
                u2, v2 = (a22h * b1 - a12 * b2) * inv, (a11h * b2 - a12 * b1) * inv
                # stage 3, at (q, q') + dt/2 (q', q'')_2
                x1, x2 = q1 + half * y1, q2 + half * y2
                r1, r2 = w1 + half * u2, w2 + half * v2
                s1, c1 = sin(x1), cos(x1)
                s2, c2 = sin(x2), cos(x2)
                sd, cd = s2 * c1 - c2 * s1, c2 * c1 + s2 * s1
                a12, ks = kmh * cd, kmh * sd
                b1 = tau1 + c1 * l1fy - s1 * l1fx + ks * r2 * r2
                b2 = tau2 + c2 * l2fy - s2 * l2fx - ks * r1 * r1
                inv = 1.0 / (ph - a12 * a12)
                u3, v3 = (a22h * b1 - a12 * b2) * inv, (a11h * b2 - a12 * b1) * inv
                # stage 4, at (q, q') + dt (q', q'')_3
                x1, x2 = q1 + dt * r1, q2 + dt * r2
                e1, e2 = w1 + dt * u3, w2 + dt * v3
                s1, c1 = sin(x1), cos(x1)
                s2, c2 = sin(x2), cos(x2)
                sd, cd = s2 * c1 - c2 * s1, c2 * c1 + s2 * s1
                a12, ks = kme * cd, kme * sd
                b1 = tau1 + c1 * l1fy - s1 * l1fx + ks * e2 * e2
                b2 = tau2 + c2 * l2fy - s2 * l2fx - ks * e1 * e1
                inv = 1.0 / (pe - a12 * a12)
                u4, v4 = (a22e * b1 - a12 * b2) * inv, (a11e * b2 - a12 * b1) * inv
                # y += dt/6 (k1 + 2 k2 + 2 k3 + k4)
                q1 += sixth * (w1 + 2.0 * (y1 + r1) + e1)
                q2 += sixth * (w2 + 2.0 * (y2 + r2) + e2)
                w1 += sixth * (u1 + 2.0 * (u2 + u3) + u4)
                w2 += sixth * (v1 + 2.0 * (v2 + v3) + v4)
                known = (ts + dt, a11e, a22e, kme, pe)
            if n > 1:  # the step's own mid-point and end (the substeps' times are t + i dt)
                m_mid, m_end = mass(t + 0.5 * h), mass(t + h)
            s1, c1 = sin(q1), cos(q1)  # sin(inf) raises ValueError
            s2, c2 = sin(q2), cos(q2)
        except (ValueError, OverflowError, ZeroDivisionError) as exc:  # sin(inf), exp overflow, singular inertia
            raise PlantDiverged(f"plant state diverged in the step at t = {t!r} s ({exc})") from None
        if not math.isfinite(q1 + q2 + w1 + w2):  # a NaN or an infinity in any of them (or a huge sum)
            self._check_finite(t, q1, q2, w1, w2)
        x, y = l1 * c1 + l2 * c2, l1 * s1 + l2 * s2  # the load's position and velocity x' = J q' (eq. 35)
        vx, vy = -l1 * s1 * w1 - l2 * s2 * w2, l1 * c1 * w1 + l2 * c2 * w2
        self._pose = (q1, q2, w1, w2, s1, c1, s2, c2, x, y, vx, vy)
        self._mass_next = known
        # F_arm = m x'' - F_H, the step's mean
        self._outputs = out = (q1, q2, w1, w2, x, y, m_end, m_mid * (vx - vx0) / h - fx, m_mid * (vy - vy0) / h - fy)
        return out

    @staticmethod
    def _check_finite(t, q1, q2, w1, w2):
        isfinite = math.isfinite
        if not (isfinite(q1) and isfinite(q2) and isfinite(w1) and isfinite(w2)):
            raise PlantDiverged(f"plant state is not finite after the step at t = {t!r} s")
