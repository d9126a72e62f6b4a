"""Load mass laws m(t) [kg] against time t [s]."""

import bisect
import math

from .validation import ParameterError, require_finite, require_nonnegative, require_positive

__all__ = ["ExponentialMass", "ConstantMass", "SquareWaveMass", "PiecewiseLinearMass", "PAPER_MASS"]


class ExponentialMass:
    """m(t) = m_final + m_delta * exp(-t / m_tau) (paper: 10 + 40 exp(-t/2))."""

    def __init__(self, m_final=10.0, m_delta=40.0, m_tau=2.0):
        self.m_final = require_positive("m_final", m_final)
        self.m_delta = require_finite("m_delta", m_delta)
        self.m_tau = require_positive("m_tau", m_tau)
        if self.m_final + min(self.m_delta, 0.0) <= 0.0:
            raise ParameterError("m_delta", m_delta, f"> -m_final = {-self.m_final!r} (mass stays positive)")

    def __call__(self, t):
        if self.m_delta == 0.0:
            return self.m_final
        return self.m_final + self.m_delta * math.exp(-t / self.m_tau)

    def function(self):
        """The same law as a plain function of t [s] (cheaper to call on every RK stage)."""
        m_final, m_delta, m_tau, exp = self.m_final, self.m_delta, self.m_tau, math.exp
        if m_delta == 0.0:
            return lambda t: m_final
        return lambda t: m_final + m_delta * exp(-t / m_tau)

    def bounds(self):
        """(min, max) of m over t >= 0 [kg]."""
        ends = (self.m_final, self.m_final + self.m_delta)
        return min(ends), max(ends)


class ConstantMass:
    """m(t) = m."""

    def __init__(self, m):
        self.m = require_positive("m_load", m)

    def __call__(self, t):
        return self.m

    def bounds(self):
        return self.m, self.m


class SquareWaveMass:
    """m(t) = m_a before ``start`` and over the first half of each ``period`` after it, m_b over the second half.

    m_a, m_b [kg] > 0, period [s] > 0, start [s] finite.  The half a time t [s] falls in is the fractional part
    of (t - start) / period, as floating point computes it (so does the C twin, plant/c/arm_plant.c): < 0.5 is m_a.
    """

    def __init__(self, m_a, m_b, period, start=0.0):
        self.m_a = require_positive("m_a", m_a)
        self.m_b = require_positive("m_b", m_b)
        self.period = require_positive("m_period", period)
        self.start = require_finite("m_start", start)

    def __call__(self, t):
        if t < self.start:
            return self.m_a
        return self.m_a if (t - self.start) / self.period % 1.0 < 0.5 else self.m_b

    def function(self):
        """The same law as a plain function of t [s]."""
        m_a, m_b, start, period = self.m_a, self.m_b, self.start, self.period

        def mass(t):
            if t < start:
                return m_a
            return m_a if (t - start) / period % 1.0 < 0.5 else m_b

        return mass

    def bounds(self):
        return min(self.m_a, self.m_b), max(self.m_a, self.m_b)


class PiecewiseLinearMass:
    """Linear interpolation in a table of (t [s], m [kg]); constant beyond its ends (a NaN time: the last mass)."""

    def __init__(self, times, masses):
        times = [require_nonnegative("mass_table.t", t) for t in times]
        masses = [require_positive("mass_table.m", m) for m in masses]
        if len(times) != len(masses) or not times:
            raise ParameterError("mass_table", (times, masses), "equal, non-empty lists of times and masses")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ParameterError("mass_table.t", times, "strictly increasing times")
        self.times, self.masses = times, masses

    def __call__(self, t):
        ts, ms = self.times, self.masses
        if t <= ts[0]:
            return ms[0]
        if not t < ts[-1]:
            return ms[-1]
        i = bisect.bisect_right(ts, t)  # the first breakpoint after t (C: the same search, one by one)
        t0, t1 = ts[i - 1], ts[i]
        return ms[i - 1] + (ms[i] - ms[i - 1]) * (t - t0) / (t1 - t0)

    def bounds(self):
        return min(self.masses), max(self.masses)


PAPER_MASS = ExponentialMass()
