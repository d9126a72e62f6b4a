"""Human-operator model: per axis F_H = sat(H(s) (x_d - x)) (paper Section V).

H(s) = K (T_z s + 1) / (T_p s + 1), paper: 500 (1 + s) / (0.1 s + 1), output
saturated at +-F_max = 100 N.  Split as H = D + (K - D) / (T_p s + 1) with the
direct feedthrough D = K T_z / T_p; the first-order lag is discretised exactly
for an input held over the macro step h:

    z_{k+1} = a z_k + (1 - a) (K - D) e_k,   a = exp(-h / T_p)
    F_k     = sat(z_k + D e_k)

x_d(t) is a minimum-jerk move from the load's position at the first sample by
(dx_d, dy_d) [m] over t_move [s] (t_move = 0: a step).
"""

import math
from dataclasses import dataclass

from .time_grid import MACRO_STEP
from .validation import check_human, check_step, require

__all__ = ["HumanParams", "HumanOperator", "minimum_jerk"]


@dataclass(frozen=True)
class HumanParams:
    """Gain K [N/m], zero/pole times T_z, T_p [s], saturation F_max [N], move (dx_d, dy_d) [m] over t_move [s]."""

    K: float = 500.0
    T_z: float = 1.0
    T_p: float = 0.1
    F_max: float = 100.0
    dx_d: float = 0.2
    dy_d: float = -0.2
    t_move: float = 0.6

    def __post_init__(self):
        check_human(self.K, self.T_z, self.T_p, self.F_max, self.t_move)
        require("Human", "dx_d", self.dx_d)
        require("Human", "dy_d", self.dy_d)


def minimum_jerk(t, t_move):
    """Normalised minimum-jerk profile s(t) in [0, 1]: 10 s^3 - 15 s^4 + 6 s^5 of s = t / t_move."""
    if t_move <= 0.0:
        return 1.0 if t >= 0.0 else 0.0
    s = t / t_move
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


class HumanOperator:
    """Sampled human: ``step(t, x, y)`` returns (F_H_x, F_H_y, x_d, y_d), held over [t, t + h).

    State: the lag's outputs ``zx``, ``zy`` [N] and the ``origin`` (x, y) [m] of the move (None until the
    first sample).
    """

    def __init__(self, params=HumanParams(), h=MACRO_STEP, t_start=0.0):
        self.params = params
        self.h = check_step(h)
        self.t_start = t_start
        self.a = math.exp(-self.h / params.T_p)
        self.D = params.K * params.T_z / params.T_p
        # bound once for step: the move, the feedthrough D, the lag's a and input gain (1 - a)(K - D), F_max
        self.constants = (params.dx_d, params.dy_d, t_start, params.t_move, self.D,
                          (1.0 - self.a) * (params.K - self.D), self.a, params.F_max)
        self.reset()

    def reset(self):
        self.zx = 0.0
        self.zy = 0.0
        self.origin = None

    def target(self, t):
        """x_d(t), y_d(t) [m]; requires the origin (first sample) to be known."""
        p = self.params
        s = minimum_jerk(t - self.t_start, p.t_move)
        return self.origin[0] + p.dx_d * s, self.origin[1] + p.dy_d * s

    def step(self, t, x, y):
        dx, dy, t_start, t_move, D, g, a, fmax = self.constants
        origin = self.origin
        if origin is None:
            self.origin = origin = (x, y)
        u = t - t_start
        s = minimum_jerk(u, t_move) if u < t_move else 1.0  # the move's profile (1 once it is over)
        xd, yd = origin[0] + dx * s, origin[1] + dy * s
        ex, ey = xd - x, yd - y  # e = x_d - x
        zx, zy = self.zx, self.zy
        fx, fy = zx + D * ex, zy + D * ey  # F = z + D e, saturated at +-F_max
        fx = fmax if fx > fmax else (-fmax if fx < -fmax else fx)
        fy = fmax if fy > fmax else (-fmax if fy < -fmax else fy)
        self.zx, self.zy = a * zx + g * ex, a * zy + g * ey  # z_{k+1} = a z_k + (1 - a)(K - D) e_k
        return fx, fy, xd, yd
