"""Cycle-wise switching of the load (and the human's gain): the linearised switched loop and its simulation.

With the load m_c [kg] (and the human's gain K_c [N/m]) constant over cycle c and free to change
from one cycle to the next, the sampled closed loop linearised at a pose at rest is the switched
linear system

    x_{c+1} = Phi_T(m_c, K_c) x_c                                    (x at phase 0 of each cycle)

with Phi_T the one-cycle monodromy of :mod:`.floquet` (live states, scaled coordinates).  The
equilibrium (at rest at the pose, zero force) is the same for every m and K, so this is the exact
first-order model of the switching loop (the state layout does not depend on m or K either).

* :func:`worst_periodic_switching` -- searches periodic switching sequences over given matrices
  for the largest growth rate per cycle rho(Phi_{i_L} ... Phi_{i_1})^(1/L): above 1, that sequence
  repeated makes the linearised loop grow (a lower bound of the joint spectral radius);
* :func:`simulate_switching` -- runs that sequence in the project's own NONLINEAR step functions
  (:class:`.floquet.CycleLoop`, the in-process closed loop's body), from the equilibrium plus a small
  perturbation, and returns the size of the state at the start of every cycle.

Units: m [kg], K [N/m], the state in floquet's scaled units (~N of force-equivalent effect).
"""

import itertools
from dataclasses import dataclass

import numpy as np

from ...plant.parameters import make_human
from ..parameters import split_parameters
from .floquet import CycleLoop, LoopSpec

__all__ = ["Switching", "worst_periodic_switching", "simulate_switching", "CycleSequenceMass"]


@dataclass
class Switching:
    """A periodic switching sequence: ``points`` [(m [kg], K [N/m] or None[, T_z [s], T_p [s] or None])] one per
    cycle, repeated (the human's times only when they are axes of the box).

    growth_per_cycle: rho(product)^(1/period) (> 1: the linearised loop grows along it);
    searched: how many sequences were tried; max_length: the longest period tried [cycles].
    """

    points: list
    growth_per_cycle: float
    searched: int
    max_length: int
    square_waves_to: int

    @property
    def period(self):
        return len(self.points)

    @property
    def grows(self):
        return self.growth_per_cycle > 1.0

    def to_dict(self):
        return {"sequence": [_point_dict(p) for p in self.points], "period_cycles": self.period,
                "growth_per_cycle": self.growth_per_cycle, "grows": self.grows, "sequences_searched": self.searched,
                "all_sequences_up_to_cycles": self.max_length, "square_waves_up_to_cycles": self.square_waves_to}


def _point_dict(point):
    """{"mass_kg", "human_K"} (+ "human_T_z_s", "human_T_p_s" for a point that names the human's times)."""
    d = {"mass_kg": point[0], "human_K": point[1]}
    if len(point) > 2:
        d.update(human_T_z_s=point[2], human_T_p_s=point[3])
    return d


def _human_point(point):
    """(m, {Human parameter: value}) of a point (m, K[, T_z, T_p]): the human's values that it gives."""
    names = ("K", "T_z", "T_p")
    return float(point[0]), {k: float(v) for k, v in zip(names, point[1:]) if v is not None}


def _radius(M):
    return float(np.abs(np.linalg.eigvals(M)).max())


def worst_periodic_switching(matrices, points, max_length=10, square_waves_to=40, budget=20000):
    """The periodic sequence over ``matrices`` (one per point of ``points``) with the largest growth per cycle.

    Tried: every sequence of length 1 .. L, L the largest <= max_length whose n^L products fit in ``budget``
    (n = len(matrices): 2 points reach 10 cycles, 4 points 7), and for every pair of points the square waves
    a cycles at one, b at the other, a, b <= square_waves_to.  Returns a :class:`Switching`.
    """
    mats = np.asarray(matrices, dtype=float)
    n = len(mats)
    best, best_seq, count, reached = -1.0, None, 0, 0
    products, seqs = mats.copy(), [(i,) for i in range(n)]
    for length in range(1, int(max_length) + 1):
        if length > 1:
            if len(seqs) * n > budget:
                break
            # [j, q] = (M_{q_L} ... M_{q_1}) M_j: the cycle at point j first, then the sequence q
            products = np.einsum("qab,jbc->jqac", products, mats).reshape(-1, *mats.shape[1:])
            seqs = [(j,) + q for j in range(n) for q in seqs]  # in the order the cycles run
        g = np.abs(np.linalg.eigvals(products)).max(axis=1) ** (1.0 / length)
        count += len(seqs)
        reached = length
        k = int(np.argmax(g))
        if g[k] > best:
            best, best_seq = float(g[k]), seqs[k]
    for i, j in itertools.combinations(range(n), 2):
        Pi, Pj = [np.eye(mats.shape[1])], [np.eye(mats.shape[1])]
        for _ in range(int(square_waves_to)):
            Pi.append(mats[i] @ Pi[-1])
            Pj.append(mats[j] @ Pj[-1])
        for a in range(1, int(square_waves_to) + 1):
            for b in range(1, int(square_waves_to) + 1):
                if a + b > reached:
                    count += 1
                    g = _radius(Pj[b] @ Pi[a]) ** (1.0 / (a + b))
                    if g > best:
                        best, best_seq = g, (i,) * a + (j,) * b
    return Switching([points[i] for i in best_seq], best, count, reached, int(square_waves_to))


class CycleSequenceMass:
    """m(t) [kg]: masses[c mod len(masses)] over cycle c = floor(t / T) (a cycle's end stage: that cycle's)."""

    def __init__(self, masses, T):
        self.masses, self.T = [float(m) for m in masses], float(T)

    def __call__(self, t):
        c = int(t / self.T * (1.0 - 1e-12))  # the step ending at (c + 1) T is still cycle c's
        return self.masses[c % len(self.masses)]

    def bounds(self):
        return min(self.masses), max(self.masses)


def simulate_switching(spec, points, cycles, perturbation=1e-2, direction=None):
    """The nonlinear loop of ``spec`` under the periodic ``points`` [(m, K[, T_z, T_p])], one per cycle (None: fixed).

    Starts at the equilibrium x* plus ``perturbation`` (scaled units, ~N) along ``direction`` (a vector
    of the full scaled state, floquet's layout; default: every state equally).  At each cycle's start
    the plant's mass law becomes that cycle's constant mass and, if K, T_z or T_p is given, the human is
    rebuilt with them (H(s) = K (T_z s + 1)/(T_p s + 1): its lag state z and move origin kept).  Returns
    (the deviations (x - x*)/S at the start of every cycle, scaled units, an array of ``cycles`` + 1 rows in
    floquet's layout; the exception that ended the run early, or None).
    """
    loop = CycleLoop(spec)
    x_star = loop.get_state()
    S = loop.scales()
    human_values = split_parameters(spec.flat_parameters())["Human"]
    d = np.ones(len(S)) if direction is None else np.asarray(direction, dtype=float)
    loop.set_state(x_star + perturbation * d / np.linalg.norm(d) * S)
    rows = [(loop.get_state() - x_star) / S]
    for c in range(int(cycles)):
        m, values = _human_point(points[c % len(points)])
        loop.plant.mass_law = loop.plant.mass_function = _constant(m)
        loop.plant.set_state(*loop.plant.state)  # forgets the last stage's mass terms
        if any(v != getattr(loop.human.params, k) for k, v in values.items()):
            old = loop.human
            human_values = human_values | values
            loop.human = make_human(human_values, h=loop.h)
            loop.human.zx, loop.human.zy, loop.human.origin = old.zx, old.zy, old.origin
        try:
            for k in range(c * loop.n_T, (c + 1) * loop.n_T):
                loop.step(k)
        except ArithmeticError as exc:  # ControllerFault, PlantDiverged: the run left its bounds
            return np.array(rows), exc
        rows.append((loop.get_state() - x_star) / S)
    return np.array(rows), None


def _constant(m):
    m = float(m)
    return lambda t: m


def with_point(spec, m, K=None, T_z=None, T_p=None):
    """``spec`` at the load m [kg] and, if given, the human's gain K [N/m] and times T_z, T_p [s]."""
    params = dict(spec.parameters)
    for name, value in (("K", K), ("T_z", T_z), ("T_p", T_p)):
        if value is not None:
            params[f"Human.{name}"] = float(value)
    return LoopSpec(m=float(m), D=spec.D, D_hat=spec.D_hat, s=spec.s, pose=spec.pose, h=spec.h, parameters=params)
