"""Stability of the sampled-data estimator loop, modelled exactly as controller/controller.py runs it.

The continuous-time certificate (eq. 15) says nothing about the loop the
controller actually closes at the macro step h [s].  During estimation, per
Cartesian axis (one axis suffices: same gains on both, and at a fixed arm pose
the axes decouple along the eigenvectors of the arm's Cartesian inertia):

* plant, over [t_k, t_{k+1}] with the inputs held (zero-order hold):
      (m + Lambda) v' = F_k + F_H + Lambda a_k
  m the load [kg]; Lambda [kg] the arm's Cartesian inertia J^-T M_R J^-1, which
  C_lin (eq. 7) compensates with the backward-difference acceleration a_k, i.e.
  one step late.  Lambda = 0 (default) is the pure load, the paper's eq. 10;
* controller at t_k: a_k = (v_k - v_{k-1}) / h (the acceleration produced over
  the previous step, by F_{k-1}), the integrator chain top-down
  eta^(i)_k = eta^(i)_{k-1} + h eta^(i+1)_k with eta^(p)_k = a_k
  (IntegratorChainEstimator.update), and F_k = -sum_{i=0..p} K_i eta^(i)_k.

Hence a_{k+1} = ((Lambda - K_p) a_k - sum_{i<p} K_i eta^(i)_k + F_H) / (m + Lambda)
and eta_{k+1} follows from a_{k+1}.  The state s_k = (eta^(0)_k, ..., eta^(p-1)_k, a_k)
obeys s_{k+1} = Phi s_k + Gamma F_H; the loop is stable iff the spectral radius of
Phi is < 1.  (The velocity v_k is an integrator of a_k that does not feed back,
so it is left out: it would only add the eigenvalue 1.)

Check for p = 1, Lambda = 0: det(z I - Phi) = 0 is
m z^2 + (K_0 h + K_1 - m) z - K_1 = 0 (paper gains: stable for m > 5 kg at h = 1e-4 s).
As h -> 0 one eigenvalue tends to (Lambda - K_p)/(m + Lambda), so |Lambda - K_p| < m + Lambda
is necessary at any h.
"""

from dataclasses import asdict, dataclass, field

import numpy as np
from comanip.plant.validation import (
    ParameterError,
    check_gains,
    require_finite,
    require_integer,
    require_nonnegative,
    require_positive,
)

from .jsonable import jsonable

__all__ = [
    "loop_matrix",
    "spectral_radius",
    "cartesian_arm_inertia",
    "SamplingResult",
    "sample_analysis",
    "spectral_radius_grid",
    "plot_spectral_radius",
]

_STABLE = 1.0 - 1e-12  # spectral radius below this counts as stable


def loop_matrix(gains, m, h, arm_inertia=0.0, delay_steps=0, compensation=0, predictor_mass=None):
    """Phi of s_{k+1} = Phi s_k + Gamma F_H (see the module doc).

    gains: K_0..K_p; m: load mass [kg]; h: macro step [s]; arm_inertia: Lambda [kg];
    delay_steps: the host's extra delay D [macro steps]; compensation: the controller's
    ``delay_steps`` setting D^, predictor_mass: its predictor's mass m^ [kg] (the
    controller uses M_min; required when D^ > 0).

    Without delay and compensation the state is s = (eta^(0..p-1), a); otherwise
    s = (eta^(0..p-1), a_k .. a_{k-D}, F_k .. F_{k-L}), L = max(D, D^), F the commanded force.
    """
    K = [float(k) for k in gains]
    p = len(K) - 1
    lam = float(arm_inertia)
    D, Dh = int(delay_steps), int(compensation)
    if D < 0 or Dh < 0:
        raise ValueError(f"delay_steps and compensation must be >= 0 (got {D}, {Dh})")
    if not (D or Dh):
        return _undelayed_loop_matrix(K, m, h, lam)
    if Dh and not (predictor_mass and predictor_mass > 0):
        raise ValueError("compensation > 0 needs the predictor's mass (> 0)")
    L = max(D, Dh)
    n = p + (D + 1) + (L + 1)
    return _advance(np.eye(n), K, p, m, h, lam, D, Dh, L, predictor_mass)  # column j: the image of e_j


def _advance(s, K, p, m, h, lam, D, Dh, L, m_hat):
    """One macro step of the delayed loop with F_H = 0, as controller/controller.py runs the window.

    ``s``: states as columns.  Plant: (m + Lambda) a_{k+1} = F_{k-D} + Lambda a_{k-D} (the force
    and C_lin's compensation both applied D steps late); controller: a^ = a_{k+1} + (F_k - F_{k-D^}) / m^,
    the chain top-down on a^, F_{k+1} = -sum_i K_i eta^(i)_{k+1} - K_p a^.
    """
    eta, a, F = s[:p], s[p:p + D + 1], s[p + D + 1:]
    a_next = (F[D] + lam * a[D]) / (m + lam)
    top = a_next + (F[0] - F[Dh]) / m_hat if Dh else a_next
    new_eta = np.empty_like(eta)
    higher = top
    force = -K[p] * top
    for i in range(p - 1, -1, -1):
        higher = eta[i] + h * higher
        new_eta[i] = higher
        force = force - K[i] * higher
    return np.vstack([new_eta, a_next, a[:D], force, F[:L]])


def _undelayed_loop_matrix(K, m, h, lam):
    p = len(K) - 1
    n = p + 1
    Phi = np.zeros((n, n))
    # a_{k+1} as a row acting on s_k
    a_row = np.zeros(n)
    a_row[:p] = [-k / (m + lam) for k in K[:p]]
    a_row[p] = (lam - K[p]) / (m + lam)
    Phi[p] = a_row
    higher = a_row  # eta^(i+1)_{k+1} as a row on s_k
    for i in range(p - 1, -1, -1):
        row = h * higher
        row[i] += 1.0
        Phi[i] = row
        higher = row
    return Phi


def spectral_radius(gains, m, h, arm_inertia=0.0, delay_steps=0, compensation=0, predictor_mass=None):
    """max |eig(Phi)| of :func:`loop_matrix`; < 1 means the sampled estimator loop is stable."""
    Phi = loop_matrix(gains, m, h, arm_inertia, delay_steps, compensation, predictor_mass)
    return float(np.abs(np.linalg.eigvals(Phi)).max())


def _worst_radius(gains, m, h, inertias, delay=0, compensation=0, predictor_mass=None):
    return max(spectral_radius(gains, m, h, lam, delay, compensation, predictor_mass) for lam in inertias)


def cartesian_arm_inertia(arm=None, q=None):
    """Eigenvalues [kg] of the arm's Cartesian inertia Lambda = J^-T M_R J^-1 at pose q [rad].

    Defaults: the paper's arm at its initial pose (pi/6, 2 pi/3) (about 0.67 and 2.67 kg).
    """
    from comanip.plant.arm import PAPER_ARM, jacobian, mass_matrix
    from comanip.plant.integrator import PAPER_Q0

    arm = arm or PAPER_ARM
    q = q or PAPER_Q0
    m11, m12, m22 = mass_matrix(arm, *q)
    j11, j12, j21, j22 = jacobian(arm, *q)
    J = np.array([[j11, j12], [j21, j22]])
    Ji = np.linalg.inv(J)
    L = Ji.T @ np.array([[m11, m12], [m12, m22]]) @ Ji
    return [float(v) for v in np.linalg.eigvalsh(0.5 * (L + L.T))]


@dataclass
class SamplingResult:
    """Outcome of :func:`sample_analysis` (masses in kg, steps in s).

    spectral_radius: [[m, radius], ...] over the mass grid (worst over the arm inertias and
      the host delays);
    stable: radius < 1 at every grid mass in [M_min, M_max] (for every host delay);
    min_stable_mass: smallest m such that every mass in [m, M_max] is stable at h
      (None if M_max itself is unstable; equal to mass_search_floor if stable down to it);
    max_stable_step_s: largest h' such that every step in (h_floor, h'] is stable at M_min
      (None if unstable even at the smallest step tried);
    arm_inertia: the Lambda values [kg] used (0: pure load);
    delay_steps: the host delays D checked [macro steps]; compensation: the controller's
      delay_steps setting D^ for each; predictor_mass: the predictor's mass (M_min) [kg];
    by_delay: the same figures per host delay (when more than one was checked).
    """

    gains: list
    M_min: float
    M_max: float
    h: float
    arm_inertia: list
    spectral_radius: list
    stable: bool
    worst_mass: float
    worst_radius: float
    min_stable_mass: float = None
    mass_search_floor: float = None
    max_stable_step_s: float = None
    step_search_range_s: list = field(default_factory=list)
    delay_steps: list = field(default_factory=lambda: [0])
    compensation: list = field(default_factory=lambda: [0])
    predictor_mass: float = None
    by_delay: list = None
    model: str = (
        "one axis, load m (+ arm inertia Lambda compensated by C_lin one step late), zero-order hold, "
        "backward-difference acceleration, top-down integrator chain; the host applies force and "
        "compensation D steps late, the controller predicts D^ steps with M_min (controller/controller.py)"
    )

    def to_dict(self):
        return jsonable(asdict(self))


def _boundary(f_stable, x_bad, x_good, rtol=1e-6):
    """Bisection between an unstable x_bad and a stable x_good; returns the stable side."""
    for _ in range(200):
        if abs(x_good - x_bad) <= rtol * max(abs(x_good), abs(x_bad)):
            break
        mid = 0.5 * (x_bad + x_good)
        if f_stable(mid):
            x_good = mid
        else:
            x_bad = mid
    return x_good


def _inertias(arm_inertia):
    if arm_inertia is None:
        return [0.0]
    vals = [arm_inertia] if np.isscalar(arm_inertia) else list(arm_inertia)
    if not vals:
        return [0.0]
    return [require_nonnegative("arm_inertia", v) for v in vals]


def _delays(delay_steps, compensation):
    """[(D, D^), ...]: host delays with the controller's setting for each (None: D^ = D)."""
    from comanip.controller.controller import MAX_DELAY_STEPS

    values = [delay_steps] if np.isscalar(delay_steps) else list(delay_steps)
    if not values:
        values = [0]
    out = []
    for d in values:
        D = require_integer("delay_steps", d, 0)
        Dh = D if compensation is None else require_integer("compensation", compensation, 0)
        if Dh > MAX_DELAY_STEPS:
            raise ParameterError("compensation", Dh, f"an integer in [0, {MAX_DELAY_STEPS}] (the controller's range)")
        out.append((D, Dh))
    return out


def _figures(gains, M_min, M_max, h, inertias, pairs, m_hat, masses):
    """Radii over the mass grid and the mass/step limits, worst over ``pairs`` of (D, D^)."""

    def worst(m, hh):
        return max(_worst_radius(gains, m, hh, inertias, D, Dh, m_hat) for D, Dh in pairs)

    radii = [worst(m, h) for m in masses]
    i = int(np.argmax(radii))
    out = {"spectral_radius": [[float(m), float(r)] for m, r in zip(masses, radii)],
           "stable": all(r < _STABLE for r in radii), "worst_mass": float(masses[i]), "worst_radius": float(radii[i])}

    # Smallest mass that stays stable (every mass from it up to M_max stable): log grid down from M_max.
    floor = M_min * 1e-3
    out["mass_search_floor"] = floor
    grid_m = np.geomspace(M_max, floor, 400)
    out["min_stable_mass"] = None

    def mass_ok(m):
        return worst(m, h) < _STABLE

    if mass_ok(M_max):
        out["min_stable_mass"] = floor
        for a, b in zip(grid_m[:-1], grid_m[1:]):
            if not mass_ok(b):
                out["min_stable_mass"] = float(_boundary(mass_ok, b, a))
                break

    # Largest step that stays stable at M_min (every step from the floor up to it): log grid up.
    h_lo, h_hi = h * 1e-3, h * 1e3
    out["step_search_range_s"] = [h_lo, h_hi]
    grid_h = np.geomspace(h_lo, h_hi, 400)
    out["max_stable_step_s"] = None

    def step_ok(hh):
        return worst(M_min, hh) < _STABLE

    if step_ok(h_lo):
        out["max_stable_step_s"] = h_hi
        for a, b in zip(grid_h[:-1], grid_h[1:]):
            if not step_ok(b):
                out["max_stable_step_s"] = float(_boundary(step_ok, b, a))
                break
    return out


def sample_analysis(gains, M_min, M_max, h, arm_inertia=0.0, n_masses=41, delay_steps=0, compensation=None):
    """Spectral radius of the sampled estimator loop over the mass range at the macro step h.

    Parameters
    ----------
    gains : sequence of float
        K_0 .. K_p [N/m, N s/m, ...].
    M_min, M_max : float
        Mass range [kg].
    h : float
        Macro step [s] (the controller's Controller.h; 1e-4 in the paper scenario).
    arm_inertia : float or sequence of float
        Cartesian arm inertia Lambda [kg] (0: pure load; e.g. :func:`cartesian_arm_inertia`);
        with several values the worst radius is taken.
    n_masses : int
        Masses on the even grid over [M_min, M_max].
    delay_steps : int or sequence of int
        The host's extra delay D [macro steps] (0: Gauss-Seidel, 1: Jacobi-like hosts); with
        several values every figure is the worst over them, and ``by_delay`` has each.
    compensation : int, optional
        The controller's ``delay_steps`` parameter D^ (its predictor uses m^ = M_min); default:
        D^ = D for each host delay (the controller told the truth).

    Returns
    -------
    SamplingResult
    """
    gains = check_gains(gains, M_min, M_max)
    M_min, M_max = float(M_min), float(M_max)
    h = require_positive("h", h)
    inertias = _inertias(arm_inertia)
    pairs = _delays(delay_steps, compensation)
    masses = np.linspace(M_min, M_max, max(2, int(n_masses)))
    worst = _figures(gains, M_min, M_max, h, inertias, pairs, M_min, masses)
    res = SamplingResult(gains=gains, M_min=M_min, M_max=M_max, h=h, arm_inertia=inertias,
                         delay_steps=[D for D, _ in pairs], compensation=[Dh for _, Dh in pairs],
                         predictor_mass=M_min, **worst)
    if len(pairs) > 1:
        res.by_delay = []
        for D, Dh in pairs:
            one = _figures(gains, M_min, M_max, h, inertias, [(D, Dh)], M_min, masses)
            del one["spectral_radius"], one["mass_search_floor"], one["step_search_range_s"]
            res.by_delay.append({"delay_steps": D, "compensation": Dh, **one})
    return res


def spectral_radius_grid(gains, masses, steps, arm_inertia=0.0):
    """Array [len(steps), len(masses)] of spectral radii (worst over the arm inertias)."""
    inertias = _inertias(arm_inertia)
    return np.array([[_worst_radius(gains, m, hh, inertias) for m in masses] for hh in steps])


def plot_spectral_radius(path, gains, M_min, M_max, h, arm_inertia=0.0, n=120):
    """Heat map of the spectral radius against mass and macro step, rho = 1 contour, chosen h marked.

    Writes a PNG (matplotlib, Agg backend) to ``path`` and returns the path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    gains = check_gains(gains, M_min, M_max)
    h = require_positive("h", h)
    require_finite("n", n)
    masses = np.linspace(0.05 * M_max, 1.1 * M_max, n)
    steps = np.geomspace(h / 10.0, h * 10.0, n)
    R = spectral_radius_grid(gains, masses, steps, arm_inertia)
    fig, ax = plt.subplots(figsize=(7.5, 5.0), dpi=120)
    norm = TwoSlopeNorm(vmin=0.0, vcenter=1.0, vmax=2.0)
    mesh = ax.pcolormesh(masses, steps, np.clip(R, 0.0, 2.0), cmap="RdBu_r", norm=norm, shading="auto")
    cbar = fig.colorbar(mesh, ax=ax)
    cbar.set_label("spectral radius of the sampled loop (clipped at 2)")
    ax.contour(masses, steps, R, levels=[1.0], colors="k", linewidths=1.5)
    ax.plot([], [], color="k", lw=1.5, label="spectral radius = 1 (stability boundary)")
    ax.axhline(h, color="gold", lw=2, ls="--", label=f"chosen h = {h:g} s")
    ax.axvspan(M_min, M_max, color="0.5", alpha=0.15, label=f"mass range [{M_min:g}, {M_max:g}] kg")
    ax.set_yscale("log")
    ax.set_xlabel("load mass m [kg]")
    ax.set_ylabel("macro step h [s]")
    lam = _inertias(arm_inertia)
    lam_txt = "pure load" if lam == [0.0] else "arm inertia " + ", ".join(f"{v:.3g}" for v in lam) + " kg"
    gtxt = ", ".join(f"K_{i}={k:g}" for i, k in enumerate(gains))
    ax.set_title(f"Sampled estimator loop: {gtxt}\n({lam_txt}; blue stable, red unstable)", fontsize=10)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
