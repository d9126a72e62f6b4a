"""Certificates for time-varying loads (and human gains) at cycle granularity (``comanip design certify``).

The question
------------
The load m [kg] (and the human's gain K [N/m] and times T_z, T_p [s], Human.K, T_z, T_p of
H(s) = K (T_z s + 1)/(T_p s + 1)) may change from one control cycle T to the next, arbitrarily fast,
anywhere in a box [m_lo, m_hi] x [K_lo, K_hi] x [T_z lo, hi] x [T_p lo, hi] (each human axis optional).
Linearised at a pose at rest (floquet.py: the equilibrium is the same for every m and K), the loop is the
switched system x_{c+1} = Phi_T(m_c, K_c) x_c (switching.py).  It is exponentially stable for EVERY such
sequence if one quadratic Lyapunov function V(x) = x^T P x contracts along every cycle map:

    P = P^T > 0,   Phi_T(m, K)^T P Phi_T(m, K) <= rho^2 P,   rho < 1,   for all (m, K) in the box   (*)

i.e. ||Phi_T(m, K)||_P <= rho (the P-induced norm), so V falls by rho^2 per cycle whatever the sequence.

How it is checked
-----------------
* the LMIs (*) are imposed at the box's vertices and an even grid inside it (cvxpy; the smallest rho is found
  by bisection, the P returned is re-checked with numpy: ``rho_grid`` = max ||Phi_T||_P over the grid, the
  number the answer rests on, not the solver's);
* the gridding's margin: ||Phi_T||_P is evaluated on a check grid ``refine`` times denser (``rho_check``),
  and a Lipschitz estimate of Phi_T in the P norm between adjacent check points (finite differences,
  L_m [1/kg], L_K [m/N], L_Tz, L_Tp [1/s]) bounds every point between them: ``rho_bound`` = rho_check +
  (L_m dm + L_K dK + L_Tz dT_z + L_Tp dT_p)/2 (the check grid's spacings; 0 along a fixed axis).
  ``certified`` needs rho_bound < 1; with rho_check < 1 <= rho_bound the verdict is "grid only" (the LMIs
  hold at every point checked, the estimate does not close the gaps).
* Where no common P exists: the largest certified sub-ranges of the mass (bisection on the upper end with
  the lower kept, and on the lower end with the upper kept, each sub-range gridded afresh); the smallest
  dwell time tau [cycles] it certifies -- every sequence that keeps (m, K) constant for at least tau cycles
  between changes, among the check grid's points -- with mode-dependent Lyapunov functions P_i
  (Phi_i^T P_i Phi_i - P_i = -I, and ||Phi_i^tau||_{P_i -> P_j} < 1 for every pair: Geromel & Colaneri's
  condition in discrete time; :func:`dwell_time`); and the periodic switching
  sequence with the largest growth per cycle (switching.py), which, above 1, shows that no certificate can
  exist (the linearised loop grows along it).

Numerics: the monodromies are floquet's (scaled coordinates, live states only).  Every SDP is posed after
a similarity z = R x with R from the discrete Lyapunov solution of the box's centre matrix (Phi_c^T P_0
Phi_c - rho_0^2 P_0 = -I, P_0 = R^T R), which makes the centre a contraction in the 2-norm and the
problem well conditioned (P is ~1e7-conditioned in floquet's coordinates).  P is reported in floquet's
scaled coordinates, scaled to lambda_min = 1.

Units: m [kg], K [N/m], rho per cycle (T = Controller.T), tau in cycles.
"""

import itertools
import math
import time
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.linalg as sla

from ...plant.errors import Error
from .floquet import CycleLoop, _pose, monodromy
from .jsonable import jsonable
from .lmi import SolverFailed, _solve
from .switching import with_point, worst_periodic_switching

__all__ = ["Certificate", "NotComparable", "certify", "common_lyapunov", "dwell_time", "p_norm"]

_MARGIN = 1e-9  # a verified rho must stay below 1 - this (a strict contraction)
_TARGET = 1.0 - 1e-5  # the rho the SDPs are first posed at: their solutions sit on the boundary, to ~1e-9


class NotComparable(Error, RuntimeError):
    """The cycle maps of two points of the box act on different live states: one V cannot compare them."""


def p_norm(P, M):
    """||M||_P = max_x sqrt(x^T M^T P M x / x^T P x): the P-induced norm (P = P^T > 0)."""
    R = np.linalg.cholesky(0.5 * (P + P.T)).T  # P = R^T R
    return float(np.linalg.norm(R @ M @ np.linalg.inv(R), 2))


# ----------------------------------------------------------------------------- the monodromies over a box


class _Matrices:
    """Floquet's live monodromies at (m, K, T_z, T_p), cached; every point must have the same live states."""

    def __init__(self, spec, eps):
        self.spec, self.eps, self.cache, self.live, self.names, self.count = spec, eps, {}, None, None, 0

    def __call__(self, m, K=None, T_z=None, T_p=None):
        key = (round(float(m), 12), *(None if v is None else round(float(v), 9) for v in (K, T_z, T_p)))
        if key not in self.cache:
            mono = monodromy(with_point(self.spec, m, K, T_z, T_p), self.eps)
            self.count += 1
            if self.live is None:
                self.live, self.names = mono.live, [n for n, lv in zip(mono.names, mono.live) if lv]
            elif not (mono.live == self.live).all():
                raise NotComparable(f"the live states of the loop differ at m = {m:g} kg, K = {K}{_times(T_z, T_p)} "
                                    "from the box's first point: its cycle maps cannot share one Lyapunov function")
            self.cache[key] = mono.matrix[np.ix_(self.live, self.live)]
        return self.cache[key]


def _times(T_z, T_p):
    """', T_z = 1 s, T_p = 0.1 s' for the human's times that are axes of the box ('' for none), for messages."""
    return "".join(f", {name} = {v:g} s" for name, v in (("T_z", T_z), ("T_p", T_p)) if v is not None)


def _axis(lo, hi, n):
    return [float(lo)] if hi is None or hi == lo else [float(v) for v in np.linspace(lo, hi, int(n))]


def _human_axis(value_range, n):
    """A human parameter's grid: [None] (fixed at its value) or n points over its range, ends included."""
    return [None] if value_range is None else _axis(value_range[0], value_range[1], n)


def _grid(*axes):
    """Every point (m, K, T_z, T_p) of the product of the axes (masses, then the human's; missing ones: None)."""
    axes = list(axes) + [[None]] * (4 - len(axes))
    return list(itertools.product(*axes))


def _refined(values, refine):
    """The check grid's axis: ``refine`` times denser than ``values`` (a fixed axis [None] or [v] stays)."""
    if values[0] is None or len(values) < 2:
        return list(values)
    return _axis(values[0], values[-1], (len(values) - 1) * refine + 1)


def _public(point):
    """A point as the answer shows it: (m, K) when T_z and T_p are fixed (the answer before they were axes)."""
    return tuple(point[:2]) if point[2] is None and point[3] is None else tuple(point)


def _precondition(center):
    """R with R Phi_c R^-1 a contraction in the 2-norm: P_0 = R^T R solves Phi_c^T P_0 Phi_c - rho_0^2 P_0 = -I."""
    r = float(np.abs(np.linalg.eigvals(center)).max())
    if not r < 1.0:
        return np.eye(len(center))
    rho0 = 0.5 * (1.0 + r)
    P0 = sla.solve_discrete_lyapunov((center / rho0).T, np.eye(len(center)))
    return np.linalg.cholesky(0.5 * (P0 + P0.T)).T


# ----------------------------------------------------------------------------- one common P


class _CommonP:
    """min kappa s.t. I <= P <= kappa I, Mt_i^T P Mt_i <= rho^2 P (rho^2 a cvxpy Parameter: compiled once)."""

    def __init__(self, Mt, solver=None):
        import cvxpy as cp

        n = Mt[0].shape[0]
        self.P, self.kappa = cp.Variable((n, n), symmetric=True), cp.Variable()
        self.r2 = cp.Parameter(nonneg=True)
        eye = np.eye(n)
        cons = [self.P >> eye, self.P << self.kappa * eye]
        for M in Mt:
            X = self.r2 * self.P - M.T @ self.P @ M
            cons.append(0.5 * (X + X.T) >> 0)
        self.problem, self.solver = cp.Problem(cp.Minimize(self.kappa), cons), solver

    def __call__(self, rho):
        self.r2.value = float(rho) ** 2
        with warnings.catch_warnings():  # "solution may be inaccurate": every P is re-checked with numpy
            warnings.simplefilter("ignore", UserWarning)
            status = _solve(self.problem, self.solver)
        if self.P.value is None or status.startswith("infeasible"):
            return None
        return 0.5 * (self.P.value + self.P.value.T)


def common_lyapunov(matrices, best=True, steps=12, solver=None):
    """A common P for ``matrices`` (the LMIs (*)): (P in the matrices' coordinates, rho_grid) or (None, None).

    rho_grid = max_i ||M_i||_P (numpy, re-checked): < 1 when P certifies.  best=True: bisection on rho
    between the largest spectral radius (no P does better) and 1 for the smallest rho_grid; False: the
    first P found at rho = 1 - 1e-5 (the SDP is posed there: its solution sits on its boundary to ~1e-9).
    """
    center = matrices[len(matrices) // 2]
    R = _precondition(center)
    Ri = np.linalg.inv(R)
    Mt = [R @ M @ Ri for M in matrices]
    r_max = max(float(np.abs(np.linalg.eigvals(M)).max()) for M in matrices)
    if not r_max < 1.0:
        return None, None
    problem = _CommonP(Mt, solver)

    def attempt(rho):
        Pt = problem(rho)
        if Pt is None:
            return None, None
        got = max(p_norm(Pt, M) for M in Mt)
        return (Pt, got) if got < 1.0 - _MARGIN else (None, None)

    Pt, got = attempt(_TARGET)
    if Pt is None:
        return None, None
    if best:
        lo, hi = r_max, min(got, _TARGET)
        for _ in range(int(steps)):
            mid = 0.5 * (lo + hi)
            try:
                cand, g = attempt(mid)
            except SolverFailed:  # near the spectral radius the SDP degenerates: the P found so far stands
                cand = None
            if cand is None:
                lo = mid
            else:
                hi = mid
                if g < got:
                    Pt, got = cand, g
    P = R.T @ Pt @ R  # z^T Pt z with z = R x
    P /= np.linalg.eigvalsh(P).min()
    return P, float(max(p_norm(P, M) for M in matrices))


# ----------------------------------------------------------------------------- a dwell time


def _own_lyapunov(M):
    """R with R^T R = P(m): the mode's own Lyapunov function, Phi^T P Phi - P = -I (||Phi||_P < 1 exactly)."""
    P = sla.solve_discrete_lyapunov(M.T, np.eye(len(M)))
    return np.linalg.cholesky(0.5 * (P + P.T)).T


def dwell_time(matrices, tau_max=256):
    """The smallest dwell tau [cycles] <= tau_max certified by mode-dependent Lyapunov functions, and its margin.

    Each point i of ``matrices`` (the check grid) gets its own V_i = x^T P_i x, Phi_i^T P_i Phi_i - P_i = -I,
    so V_i falls along every cycle spent at i.  A change from i to j after k >= tau cycles at i is safe when
    ||Phi_i^tau||_{P_i -> P_j} = ||R_j Phi_i^tau R_i^-1||_2 < 1 for every pair (Geromel & Colaneri's
    condition in discrete time; at tau it implies every k >= tau).  Returns (tau, the largest such norm at
    tau) or (None, the smallest of the largest norms seen).  Every point must be stable (radius < 1).
    """
    Rs = np.array([_own_lyapunov(M) for M in matrices])
    Ri = [np.linalg.inv(R) for R in Rs]
    X = [np.eye(len(M)) for M in matrices]  # Phi_i^tau
    best = math.inf
    for tau in range(1, int(tau_max) + 1):
        worst = 0.0
        for i, M in enumerate(matrices):
            X[i] = M @ X[i]
            worst = max(worst, float(np.linalg.norm(Rs @ (X[i] @ Ri[i]), ord=2, axis=(1, 2)).max()))
        best = min(best, worst)
        if worst < 1.0 - _MARGIN:
            return tau, worst
    return None, best


# ----------------------------------------------------------------------------- the answer


@dataclass
class Certificate:
    """The answer of :func:`certify` (units: kg, N/m, rho per cycle, tau in cycles, s).

    verdict: 'certified' (rho_bound < 1), 'grid only' (rho_check < 1 <= rho_bound) or 'not certified';
    rho_grid / rho_check / rho_bound: max ||Phi_T||_P over the LMI grid / the check grid / the Lipschitz
    bound over the whole box; lipschitz_mass [1/kg], lipschitz_gain [m/N]: the estimates used;
    spectral_radius_max: the largest constant-load radius on the check grid (a necessary condition);
    check_points: [[m, K, constant-load spectral radius, ||Phi_T||_P]] at every check point (with a P);
    P: the certificate (floquet's scaled live coordinates, ``states``), lambda_min = 1; kappa its condition;
    sub_range_keeping_lo / sub_range_keeping_hi: the largest certified [m_lo, x] / [x, m_hi] (None: none, or not
    searched); dwell_time_cycles: the smallest certified dwell tau among the check grid's points (None: none
    up to dwell_time_searched_to), dwell_cross_norm: its largest ||Phi_i^tau||_{P_i -> P_j} (< 1);
    worst_switching: switching.Switching.to_dict() of the vertices' search (growth per cycle > 1 proves
    that no certificate exists).
    With the human's times as axes (H(s) = K (T_z s + 1)/(T_p s + 1)): human_tz_range / human_tp_range [s],
    grid_tz / grid_tp [s] (their LMI grids), lipschitz_tz / lipschitz_tp [1/s]; check_points' rows and
    worst_constant_point then hold [m, K, T_z, T_p, ...] (K, T_z, T_p None where fixed); None without them.
    """

    mass_range_kg: list
    human_gain_range: list
    delay_steps: int
    compensation: int
    model_error: float
    pose_rad: list
    h_s: float
    T_s: float
    parameters: dict
    grid_masses_kg: list
    grid_gains: list
    check_refine: int
    verdict: str
    certified: bool
    rho_grid: float = None
    rho_check: float = None
    rho_bound: float = None
    lipschitz_mass: float = None
    lipschitz_gain: float = None
    spectral_radius_max: float = None
    worst_constant_point: list = None
    check_points: list = None
    states: list = field(default_factory=list)
    P: list = None
    kappa: float = None
    reason: str = ""
    sub_range_keeping_lo: list = None
    sub_range_keeping_hi: list = None
    sub_range_tolerance_kg: float = None
    dwell_time_cycles: int = None
    dwell_time_searched_to: int = None
    dwell_cross_norm: float = None
    worst_switching: dict = None
    monodromies: int = 0
    seconds: float = 0.0
    human_tz_range: list = None
    human_tp_range: list = None
    grid_tz: list = None
    grid_tp: list = None
    lipschitz_tz: float = None
    lipschitz_tp: float = None
    claims: str = ("exponential stability of the loop linearised at the pose, for every sequence of cycle-wise "
                   "constant masses (and human gains) in the box; not: the nonlinear loop far from the pose, "
                   "the human's saturation, variation within a cycle, or other parameters")

    def to_dict(self):
        return jsonable(asdict(self))


_LIPSCHITZ = ("lipschitz_mass", "lipschitz_gain", "lipschitz_tz", "lipschitz_tp")  # per axis: m, K, T_z, T_p


def _evaluate(mats, masses, human, refine, best=True, solver=None):
    """Common P on the grid masses x K x T_z x T_p (``human``: the three human axes, [None] when fixed); its check
    grid and Lipschitz bound.  A dict of numbers (lipschitz_* for the axes that are given, 0 along a fixed one)."""
    axes = [list(masses)] + [list(v) for v in human]
    Ms = [mats(*pt) for pt in _grid(*axes)]
    check = [_refined(v, refine) for v in axes]
    radii = {pt: float(np.abs(np.linalg.eigvals(mats(*pt))).max()) for pt in _grid(*check)}
    worst = max(radii, key=radii.get)
    out = {"spectral_radius_max": radii[worst], "worst_constant_point": list(_public(worst)), "check": check}
    if not radii[worst] < 1.0:
        K = worst[1]
        out["reason"] = (f"the constant load m = {worst[0]:g} kg" + ("" if K is None else f", K = {K:g}")
                         + _times(*worst[2:])
                         + f" is not stable (spectral radius {radii[worst]:.6f}): no sequence can be certified")
        return out
    P, rho_grid = common_lyapunov(Ms, best=best, solver=solver)
    if P is None:
        out["reason"] = "no common quadratic Lyapunov function satisfies the LMIs at the grid points"
        return out
    out.update(P=P, rho_grid=rho_grid)
    norm = {pt: p_norm(P, mats(*pt)) for pt in radii}
    out["rho_check"] = max(norm.values())
    out["check_points"] = [[*_public(pt), radii[pt], norm[pt]] for pt in radii]
    R = np.linalg.cholesky(P).T
    Ri = np.linalg.inv(R)

    def lipschitz(pairs):
        return max((np.linalg.norm(R @ (mats(*a) - mats(*b)) @ Ri, 2) / d for a, b, d in pairs), default=0.0)

    margin = 0.0
    for i, (key, c) in enumerate(zip(_LIPSCHITZ, check)):
        d = c[1] - c[0] if len(c) > 1 else 0.0  # the check grid's spacing along axis i (0: a fixed axis)
        nxt = dict(zip(c, c[1:]))
        out[key] = lipschitz([(pt, pt[:i] + (nxt[pt[i]],) + pt[i + 1:], d) for pt in radii if pt[i] in nxt]) \
            if d or i == 0 else 0.0
        margin += out[key] * d
    out["rho_bound"] = out["rho_check"] + 0.5 * margin
    if not out["rho_check"] < 1.0:
        out["reason"] = f"the grid's P does not contract at every check point (max ||Phi_T||_P {out['rho_check']:.6f})"
    elif not out["rho_bound"] < 1.0:
        out["reason"] = (f"the LMIs hold at every point checked, but the Lipschitz estimate ({out['rho_bound']:.6f}) "
                         "does not close the gaps: use a finer --grid")
    return out


def _verdict(ev):
    if ev.get("rho_bound") is not None and ev["rho_bound"] < 1.0:
        return "certified"
    if ev.get("rho_check") is not None and ev["rho_check"] < 1.0:
        return "grid only"
    return "not certified"


def _sub_range(mats, lo, hi, human, n_mass, refine, keep, tol, solver):
    """The largest certified [lo, x] (keep='lower') or [x, hi] (keep='upper'), to tol kg; None if none."""

    def ok(a, b):
        return _verdict(_evaluate(mats, _axis(a, b, n_mass), human, refine, best=False, solver=solver)) == "certified"

    if keep == "lower":
        good, bad = lo, hi
        test = lambda x: ok(lo, x)  # noqa: E731
    else:
        good, bad = hi, lo
        test = lambda x: ok(x, hi)  # noqa: E731
    while abs(bad - good) > tol:
        mid = 0.5 * (good + bad)
        if test(mid):
            good = mid
        else:
            bad = mid
    if good == (lo if keep == "lower" else hi):
        return None
    return [lo, good] if keep == "lower" else [good, hi]


def certify(spec, mass_range, human_gain_range=None, n_mass=11, n_gain=3, refine=2, sub_ranges=True,
            dwell=True, dwell_max=256, switching_length=10, square_waves_to=40, tol=0.25, eps=1e-3, solver=None,
            human_tz_range=None, human_tp_range=None, n_tz=2, n_tp=2):
    """Does one quadratic Lyapunov function certify every cycle-wise sequence in the box?  A :class:`Certificate`.

    spec: a floquet.LoopSpec (D, D_hat, s, pose, h, parameters; its m is ignored); mass_range (m_lo, m_hi) [kg];
    human_gain_range (K_lo, K_hi) [N/m], human_tz_range, human_tp_range (lo, hi) [s] of H(s) = K (T_z s + 1)/
    (T_p s + 1), each None for the value in spec's parameters (default 500, 1, 0.1); n_mass, n_gain, n_tz, n_tp:
    the LMI grid (vertices included); refine: the check grid's density (x refine per axis).  If not certified:
    sub_ranges (bisection to tol kg), dwell (the smallest dwell time up to dwell_max cycles), and the periodic
    switching search over the box's corners (all sequences up to switching_length cycles, square waves up to
    square_waves_to cycles each way).
    """
    t0 = time.perf_counter()
    lo, hi = float(mass_range[0]), float(mass_range[1])
    masses = _axis(lo, hi, n_mass)
    human = [_human_axis(human_gain_range, n_gain), _human_axis(human_tz_range, n_tz),
             _human_axis(human_tp_range, n_tp)]
    mats = _Matrices(spec, eps)
    ev = _evaluate(mats, masses, human, int(refine), solver=solver)
    verdict = _verdict(ev)
    pose = list(_pose(spec.pose, spec.parameters))
    cert = Certificate(
        mass_range_kg=[lo, hi], human_gain_range=None if human_gain_range is None else list(human_gain_range),
        delay_steps=spec.D, compensation=spec.D_hat, model_error=spec.s, pose_rad=pose,
        h_s=spec.h, T_s=CycleLoop(spec).n_T * spec.h, parameters=dict(spec.parameters), grid_masses_kg=masses,
        grid_gains=human[0], check_refine=int(refine), verdict=verdict, certified=verdict == "certified",
        reason=ev.get("reason", ""),
    )  # fmt: skip
    for k in ("rho_grid", "rho_check", "rho_bound", "lipschitz_mass", "lipschitz_gain", "spectral_radius_max",
              "worst_constant_point", "check_points"):
        setattr(cert, k, ev.get(k))
    for name, value_range, axis in (("tz", human_tz_range, human[1]), ("tp", human_tp_range, human[2])):
        if value_range is not None:  # the human's times as axes: their numbers (None without them)
            setattr(cert, f"human_{name}_range", list(value_range))
            setattr(cert, f"grid_{name}", axis)
            setattr(cert, f"lipschitz_{name}", ev.get(f"lipschitz_{name}"))
    if human_tz_range is not None or human_tp_range is not None:
        if cert.reason.endswith("use a finer --grid"):
            cert.reason += " (and --tz-grid, --tp-grid for the human's times)"
        cert.claims = cert.claims.replace("(and human gains)", "(and the human's K, T_z and T_p in their ranges)")
    if ev.get("P") is not None:
        e = np.linalg.eigvalsh(ev["P"])
        cert.P, cert.kappa = ev["P"].tolist(), float(e.max() / e.min())
    cert.states = list(mats.names or [])
    if not cert.certified:
        if sub_ranges:
            cert.sub_range_tolerance_kg = tol
            cert.sub_range_keeping_lo = _sub_range(mats, lo, hi, human, n_mass, int(refine), "lower", tol, solver)
            cert.sub_range_keeping_hi = _sub_range(mats, lo, hi, human, n_mass, int(refine), "upper", tol, solver)
        if dwell and ev["spectral_radius_max"] < 1.0:
            check = _grid(*ev["check"])
            cert.dwell_time_searched_to = int(dwell_max)
            cert.dwell_time_cycles, cert.dwell_cross_norm = dwell_time([mats(*p) for p in check], dwell_max)
        corners = _grid([lo, hi], *([v[0], v[-1]] if v[0] is not None else v for v in human))
        sw = worst_periodic_switching([mats(*p) for p in corners], [_public(p) for p in corners], switching_length,
                                      square_waves_to)
        cert.worst_switching = sw.to_dict()
    cert.monodromies, cert.seconds = mats.count, time.perf_counter() - t0
    return cert
