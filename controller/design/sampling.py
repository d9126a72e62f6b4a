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

from plant.validation import check_gains, require_finite, require_nonnegative, require_positive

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


def loop_matrix(gains, m, h, arm_inertia=0.0):
    """Phi of s_{k+1} = Phi s_k + Gamma F_H, state s = (eta^(0..p-1), a) (see the module doc).

    gains: K_0..K_p; m: load mass [kg]; h: macro step [s]; arm_inertia: Lambda [kg].
    """
    K = np.asarray(gains, dtype=float)
    p = len(K) - 1
    lam = float(arm_inertia)
    n = p + 1
    Phi = np.zeros((n, n))
    # a_{k+1} as a row acting on s_k
    a_row = np.zeros(n)
    a_row[:p] = -K[:p] / (m + lam)
    a_row[p] = (lam - K[p]) / (m + lam)
    Phi[p] = a_row
    higher = a_row  # eta^(i+1)_{k+1} as a row on s_k
    for i in range(p - 1, -1, -1):
        row = h * higher
        row[i] += 1.0
        Phi[i] = row
        higher = row
    return Phi


def spectral_radius(gains, m, h, arm_inertia=0.0):
    """max |eig(Phi)| of :func:`loop_matrix`; < 1 means the sampled estimator loop is stable."""
    return float(np.abs(np.linalg.eigvals(loop_matrix(gains, m, h, arm_inertia))).max())


def _worst_radius(gains, m, h, inertias):
    return max(spectral_radius(gains, m, h, lam) for lam in inertias)


def cartesian_arm_inertia(arm=None, q=None):
    """Eigenvalues [kg] of the arm's Cartesian inertia Lambda = J^-T M_R J^-1 at pose q [rad].

    Defaults: the paper's arm at its initial pose (pi/6, 2 pi/3) (about 0.67 and 2.67 kg).
    """
    from plant.arm import PAPER_ARM, jacobian, mass_matrix
    from plant.integrator import PAPER_Q0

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

    spectral_radius: [[m, radius], ...] over the mass grid (worst over the arm inertias);
    stable: radius < 1 at every grid mass in [M_min, M_max];
    min_stable_mass: smallest m such that every mass in [m, M_max] is stable at h
      (None if M_max itself is unstable; equal to mass_search_floor if stable down to it);
    max_stable_step_s: largest h' such that every step in (h_floor, h'] is stable at M_min
      (None if unstable even at the smallest step tried);
    arm_inertia: the Lambda values [kg] used (0: pure load).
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
    model: str = (
        "one axis, load m (+ arm inertia Lambda compensated one step late), zero-order hold, "
        "backward-difference acceleration, top-down integrator chain (controller/controller.py)"
    )

    def to_dict(self):
        from .lmi import _jsonable

        return _jsonable(asdict(self))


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


def sample_analysis(gains, M_min, M_max, h, arm_inertia=0.0, n_masses=41):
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

    Returns
    -------
    SamplingResult
    """
    gains = check_gains(gains, M_min, M_max)
    M_min, M_max = float(M_min), float(M_max)
    h = require_positive("h", h)
    inertias = _inertias(arm_inertia)
    masses = np.linspace(M_min, M_max, max(2, int(n_masses)))
    radii = [_worst_radius(gains, m, h, inertias) for m in masses]
    i = int(np.argmax(radii))
    stable = all(r < _STABLE for r in radii)
    res = SamplingResult(
        gains=gains, M_min=M_min, M_max=M_max, h=h, arm_inertia=inertias,
        spectral_radius=[[float(m), float(r)] for m, r in zip(masses, radii)],
        stable=stable, worst_mass=float(masses[i]), worst_radius=float(radii[i]),
    )  # fmt: skip

    # Smallest mass that stays stable (every mass from it up to M_max stable): log grid down from M_max.
    floor = M_min * 1e-3
    res.mass_search_floor = floor
    grid_m = np.geomspace(M_max, floor, 400)

    def mass_ok(m):
        return _worst_radius(gains, m, h, inertias) < _STABLE

    if mass_ok(M_max):
        res.min_stable_mass = floor
        for a, b in zip(grid_m[:-1], grid_m[1:]):
            if not mass_ok(b):
                res.min_stable_mass = float(_boundary(mass_ok, b, a))
                break

    # Largest step that stays stable at M_min (every step from the floor up to it): log grid up.
    h_lo, h_hi = h * 1e-3, h * 1e3
    res.step_search_range_s = [h_lo, h_hi]
    grid_h = np.geomspace(h_lo, h_hi, 400)

    def step_ok(hh):
        return _worst_radius(gains, M_min, hh, inertias) < _STABLE

    if step_ok(h_lo):
        res.max_stable_step_s = h_hi
        for a, b in zip(grid_h[:-1], grid_h[1:]):
            if not step_ok(b):
                res.max_stable_step_s = float(_boundary(step_ok, b, a))
                break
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
