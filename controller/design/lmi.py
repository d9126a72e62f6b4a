"""LMI certificate of the human-force estimator (Theorem 2, eqs. 14-19) and gain synthesis.

One Cartesian axis is analysed: the gains K_0..K_p are the same on both axes
(docs/design.md) and the axes are decoupled (eq. 12), so a certificate for one axis
holds for each.

Error dynamics (eq. 14), eps = (e, e', ..., e^(p-1)), e = F_H - F_hat_H [N]:

    eps' = A(t) eps + B(t) v,   A(t) = companion matrix, last row -K_0 alpha .. -K_{p-1} alpha,
    alpha(t) = 1 / (m(t) + K_p) in [alpha_lo, alpha_hi] = [1/(M_max + K_p), 1/(M_min + K_p)],

and A(t) is a convex combination of the vertices A_1 (alpha_lo, eq. 16) and A_2
(alpha_hi, eq. 17).  Theorem 2 asks for P = P^T > 0 and rho > 0 with

    P A_i + A_i^T P <= -rho P,  i = 1, 2                                   (eq. 15)

Analysis finds the largest such rho (a quasi-convex problem: bisection on rho,
one SDP feasibility problem per step); synthesis finds K_0..K_{p-1} for a
wanted rho by the change of variables Q = P^{-1}, Y = K Q, under which
A_i Q + Q A_i^T + rho Q <= 0 is linear in (Q, Y) since A_i = A_0 - alpha_i e_p K.

Numerics: the companion matrices have entries from 1 to ~K_0/M, so every SDP is
posed in scaled coordinates eps~ = D^{-1} eps, D = diag(1, w, ..., w^(p-1)),
time in units of 1/w (A~ = D^{-1} A D / w, rho~ = rho / w), which makes all
entries O(1); results are mapped back to SI units.

cvxpy is imported inside the functions that need it (python-control style).
"""

import functools
import math
from dataclasses import asdict, dataclass, field

import numpy as np
from comanip.plant.errors import Error
from comanip.plant.ranges import MAX_P
from comanip.plant.validation import ParameterError, check_gains, check_mass_range, require_integer, require_positive

from .jsonable import jsonable
from .settling import settling_time_5pct

__all__ = [
    "SolverFailed",
    "DesignInfeasible",
    "AnalysisResult",
    "SynthesisResult",
    "alpha_range",
    "error_dynamics_matrix",
    "vertex_matrices",
    "lmi_residual",
    "analyze",
    "synthesize",
    "MAX_P",
]

_FEAS_TOL = 1e-7  # accepted LMI violation, relative to lambda_max(P~), when checking a solver's P~
_ACCEPTED = ("optimal", "optimal_inaccurate")
_INFEASIBLE = ("infeasible", "infeasible_inaccurate")


class SolverFailed(Error, RuntimeError):
    """The SDP solver itself failed (an exception, or a status other than optimal/infeasible)."""

    def __init__(self, detail):
        super().__init__(f"solver failed: {detail}")


class DesignInfeasible(Error, ValueError):
    """The requested design has no solution (the message says why)."""


# ----------------------------------------------------------------------------- matrices


def alpha_range(K_p, M_min, M_max):
    """(alpha_lo, alpha_hi) = (1/(M_max + K_p), 1/(M_min + K_p)) [1/kg] of eqs. 16-17."""
    return 1.0 / (M_max + K_p), 1.0 / (M_min + K_p)


def error_dynamics_matrix(gains, m):
    """A of eq. 14 for a constant mass m [kg]: companion matrix, last row -K_i / (m + K_p), i < p."""
    gains = [float(k) for k in gains]
    alpha = 1.0 / (m + gains[-1])
    return _companion(np.array(gains[:-1]), alpha)


def vertex_matrices(gains, M_min, M_max):
    """(A_1, A_2) of eqs. 16-17: eq. 14 at m = M_max (alpha_lo) and at m = M_min (alpha_hi)."""
    return error_dynamics_matrix(gains, M_max), error_dynamics_matrix(gains, M_min)


def _companion(K, alpha):
    p = len(K)
    A = np.diag(np.ones(p - 1), 1) if p > 1 else np.zeros((1, 1))
    A[-1, :] = -alpha * np.asarray(K, dtype=float)
    return A


def _scaling(w, p):
    """D = diag(1, w, ..., w^(p-1)): eps = D eps~ (eps~_k = e^(k) / w^k)."""
    return np.diag(w ** np.arange(p, dtype=float))


def _scaled(A, w):
    """A~ = D^{-1} A D / w (dimensionless)."""
    D = _scaling(w, A.shape[0])
    return np.linalg.solve(D, A @ D) / w


def lmi_residual(P, A, rho):
    """lambda_max(P A + A^T P + rho P) / lambda_max(P): <= 0 when eq. 15 holds for this vertex."""
    P = np.atleast_2d(np.asarray(P, dtype=float))
    A = np.atleast_2d(np.asarray(A, dtype=float))
    M = P @ A + A.T @ P + rho * P
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).max() / np.linalg.eigvalsh(P).max())


# ----------------------------------------------------------------------------- SDP helpers


@functools.lru_cache(maxsize=1)
def _default_solver():
    import cvxpy as cp

    return "CLARABEL" if "CLARABEL" in cp.installed_solvers() else None


def _solve(problem, solver):
    """Solve a cvxpy problem; return its status ('optimal' or 'infeasible' family) or raise SolverFailed."""
    import cvxpy as cp

    solver = solver or _default_solver()
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise SolverFailed(f"{solver or 'cvxpy default'}: {exc}") from exc
    status = problem.status
    if status in _ACCEPTED or status in _INFEASIBLE:
        return status
    raise SolverFailed(f"{solver or 'cvxpy default'} returned status {status!r} (expected optimal or infeasible)")


def _verified(Pv, At_list, rho_t):
    """True if P~ > 0 and eq. 15 holds within _FEAS_TOL (relative to lambda_max(P~))."""
    Pv = 0.5 * (Pv + Pv.T)
    if np.linalg.eigvalsh(Pv).min() <= 0.0:
        return False
    return max(lmi_residual(Pv, At, rho_t) for At in At_list) <= _FEAS_TOL


class _FeasibilityProblem:
    """Is eq. 15 feasible at rho~ (scaled coordinates)?  ``problem(rho_t)`` -> a common P~ or None.

    Bounded SDP (always feasible, so the answer never rests on an 'infeasible'
    status): maximise t s.t. trace(P~) = 1, P~ >= t I, P~ A~_i + A~_i^T P~ + rho~ P~ <= -t I.
    The normalisation trace(P~) = 1 excludes the trivial P = 0.  Feasible iff the
    optimal t >= 0 up to solver accuracy and the returned P~ passes the check.
    rho~ is a cvxpy Parameter, so the bisection compiles the problem once.
    """

    def __init__(self, At_list, solver):
        import cvxpy as cp

        self.At_list, self.solver = At_list, solver
        p = At_list[0].shape[0]
        self.P = cp.Variable((p, p), symmetric=True)
        self.t = cp.Variable()
        self.rho = cp.Parameter(nonneg=True)
        eye = np.eye(p)
        cons = [cp.trace(self.P) == 1.0, self.P >> self.t * eye]
        for At in At_list:
            M = self.P @ At + At.T @ self.P + self.rho * self.P
            cons.append(0.5 * (M + M.T) << -self.t * eye)
        self.problem = cp.Problem(cp.Maximize(self.t), cons)

    def __call__(self, rho_t):
        self.rho.value = float(rho_t)
        status = _solve(self.problem, self.solver)
        P, t = self.P.value, self.t.value
        if status in _INFEASIBLE or P is None or t is None:
            raise SolverFailed(f"the bounded feasibility SDP was reported {status!r} (it is feasible by construction)")
        if t < -1e-9:
            return None
        Pv = 0.5 * (P + P.T)
        return Pv if _verified(Pv, self.At_list, rho_t) else None


def _best_conditioned_P(At_list, rho_t, solver, fallback):
    """Among the P~ feasible at rho~, one with the smallest condition number; (P~, kappa~).

    SDP: minimise kappa s.t. I <= P~ <= kappa I and eq. 15.  Near rho_max this
    problem degenerates; then the feasibility problem's P~ (``fallback``) is kept.
    """
    import cvxpy as cp

    p = At_list[0].shape[0]
    P = cp.Variable((p, p), symmetric=True)
    kappa = cp.Variable()
    eye = np.eye(p)
    cons = [P >> eye, P << kappa * eye]
    for At in At_list:
        M = P @ At + At.T @ P + rho_t * P
        cons.append(0.5 * (M + M.T) << 0)
    Pv = None
    try:
        status = _solve(cp.Problem(cp.Minimize(kappa), cons), solver)
        if status in _ACCEPTED and P.value is not None:
            Pv = 0.5 * (P.value + P.value.T)
    except SolverFailed:
        Pv = None
    if Pv is None or not _verified(Pv, At_list, rho_t):
        Pv = fallback
    ev = np.linalg.eigvalsh(Pv)
    return Pv, float(ev.max() / ev.min())


# ----------------------------------------------------------------------------- analysis


@dataclass
class AnalysisResult:
    """Outcome of :func:`analyze` (units: s, 1/s, kg; P in SI units of eps = (e [N], e' [N/s], ...)).

    certified: a common P and rho > 0 exist (and, if a rho was asked for, it is feasible);
    reason: why not, when not certified;
    rho_max [1/s]: largest rho for which eq. 15 is feasible (0 when none);
    rho [1/s]: the rho at which P and the bounds are reported (the one asked for if it is feasible, else rho_max);
    P: a common Lyapunov matrix at rho in SI coordinates, scaled so that lambda_min(P) = 1;
    lambda_min, lambda_max: its eigenvalues; kappa = lambda_max / lambda_min;
    omega [1/s], P_scaled, kappa_scaled: the same P in the scaled coordinates eps~ (see module doc);
    iss_gain [s]: gamma(r) / r of eq. 19, 4/rho * lambda_max/lambda_min (ultimate bound on |eps| per
      unit of sup |B v|; for p = 1, B v = u' so the bound is iss_gain * sup |dF_H/dt|);
    beta_coefficient, beta_rate [1/s]: eq. 18 read as beta(r, t) = beta_coefficient * r * exp(-beta_rate t),
      beta_coefficient = sqrt(lambda_max/lambda_min), beta_rate = rho/4;
    settling_time_bound_s: the paper's 5 % settling bound 3 * 4/rho (Section IV-B; -4 ln(0.05)/rho rounded);
    settling_time_bound_beta_s: the same from eq. 18 including its sqrt(kappa) factor (scaled coordinates,
      where it is smallest): 4/rho * ln(20 sqrt(kappa_scaled)) -- equals the paper's for p = 1;
    settling_time_exact_s: worst exact 5 % settling time of the step-response error over the masses sampled
      (the vertices and an even grid between), settling_worst_mass_kg: where; settling_vertices_s: at M_min, M_max;
    T0_min_s: the estimation window must exceed this (the paper's bound); T0 < T as well.
    """

    gains: list
    M_min: float
    M_max: float
    p: int
    alpha_lo: float
    alpha_hi: float
    vertex_eigenvalues: dict
    certified: bool
    reason: str
    rho_max: float
    rho: float = None
    rho_requested: float = None
    P: list = None
    lambda_min: float = None
    lambda_max: float = None
    kappa: float = None
    omega: float = None
    P_scaled: list = None
    kappa_scaled: float = None
    iss_gain: float = None
    beta_coefficient: float = None
    beta_rate: float = None
    settling_time_bound_s: float = None
    settling_time_bound_beta_s: float = None
    settling_time_exact_s: float = None
    settling_worst_mass_kg: float = None
    settling_vertices_s: dict = field(default_factory=dict)
    T0_min_s: float = None
    axes: str = "one axis analysed; the gains are the same on both axes and the axes are decoupled (eq. 12)"

    def to_dict(self):
        """Plain JSON-ready dict (non-finite floats become None)."""
        return jsonable(asdict(self))


def _eig_text(ev):
    return ", ".join(
        f"{z.real + 0.0:.6g}{z.imag + 0.0:+.6g}j" if abs(z.imag) > 0 else f"{z.real + 0.0:.6g}" for z in ev
    )


def analyze(gains, M_min, M_max, rho=None, rtol=1e-5, n_masses=21, solver=None):
    """Certify the estimator gains over a mass range with the LMIs of eq. 15 (Theorem 2).

    Parameters
    ----------
    gains : sequence of float
        K_0 .. K_p of eq. 11 [N/m, N s/m, ...] (one axis; the same on both).
    M_min, M_max : float
        Mass range of the load [kg].
    rho : float, optional
        A decay rate [1/s] to check and report the bounds at (the paper's 4000);
        default: the largest certifiable rho.
    rtol : float
        Relative tolerance of the bisection on rho.
    n_masses : int
        Masses (evenly spaced, vertices included) at which the exact settling time is computed.
    solver : str, optional
        cvxpy solver name (default CLARABEL).

    Returns
    -------
    AnalysisResult
        ``certified`` False with a ``reason`` when no rho > 0 exists (a vertex
        matrix is not Hurwitz, or there is no common P) or the asked-for rho is infeasible.

    Raises
    ------
    ParameterError
        Invalid gains or masses (check_gains: p >= 1, K_i >= 0 for i < p, K_0 > 0, M_min + K_p > 0).
    SolverFailed
        The SDP solver failed (not the same as an infeasible LMI).
    """
    gains = check_gains(gains, M_min, M_max)
    M_min, M_max = float(M_min), float(M_max)
    p = len(gains) - 1
    if p > MAX_P:
        raise ParameterError("p", p, f"an integer in [1, {MAX_P}] (the controller's range)")
    if rho is not None:
        rho = require_positive("rho", rho)
    a_lo, a_hi = alpha_range(gains[-1], M_min, M_max)
    A1, A2 = vertex_matrices(gains, M_min, M_max)
    ev1, ev2 = np.linalg.eigvals(A1), np.linalg.eigvals(A2)
    res = AnalysisResult(
        gains=gains, M_min=M_min, M_max=M_max, p=p, alpha_lo=a_lo, alpha_hi=a_hi,
        vertex_eigenvalues={"A_1 (M_max)": jsonable([complex(z) for z in ev1]),
                            "A_2 (M_min)": jsonable([complex(z) for z in ev2])},
        certified=False, reason="", rho_max=0.0, rho_requested=rho,
    )  # fmt: skip
    # A feasible eq. 15 implies Re(lambda(A_i)) <= -rho/2: an upper bound for the bisection.
    sigma = min(-ev1.real.max(), -ev2.real.max())
    if sigma <= 0.0:
        bad, ev, m = ("A_1", ev1, M_max) if -ev1.real.max() <= 0 else ("A_2", ev2, M_min)
        res.reason = (
            f"not certifiable: vertex {bad} (m = {m:g} kg) is not Hurwitz (eigenvalues {_eig_text(ev)}), "
            "so no P > 0 and rho > 0 satisfy eq. 15"
        )
        return res
    w = float(max(np.abs(ev1).max(), np.abs(ev2).max()))
    At = [_scaled(A1, w), _scaled(A2, w)]
    hi = 2.0 * sigma / w  # scaled rho~ upper bound
    lo = hi * 1e-6
    feasible = _FeasibilityProblem(At, solver)
    best = feasible(hi)
    if best is not None:
        lo = hi
    else:
        best = feasible(lo)
        if best is None:
            res.reason = (
                "not certifiable: both vertices are Hurwitz but no common P = P^T > 0 satisfies eq. 15 "
                f"for any rho >= {lo * w:.3g} 1/s (no common quadratic Lyapunov function over the mass range)"
            )
            return res
        while hi - lo > rtol * hi:
            mid = 0.5 * (lo + hi)
            cand = feasible(mid)
            if cand is None:
                hi = mid
            else:
                lo, best = mid, cand
    res.rho_max = lo * w
    res.certified = True
    rho_rep = res.rho_max
    if rho is not None:
        if rho <= res.rho_max:
            rho_rep = rho
            at_rho = feasible(rho / w)
            best = at_rho if at_rho is not None else best
        else:
            res.certified = False
            res.reason = f"not certifiable at rho = {rho:g} 1/s: the largest feasible rho is {res.rho_max:.6g} 1/s"
    _fill_bounds(res, _best_conditioned_P(At, rho_rep / w, solver, best), rho_rep, w, p)
    _fill_settling(res, gains, M_min, M_max, n_masses)
    return res


def _fill_bounds(res, best, rho, w, p):
    Pt, kappa_t = best
    D_inv = np.linalg.inv(_scaling(w, p))
    P = D_inv @ Pt @ D_inv  # V = eps~^T P~ eps~ = eps^T D^-1 P~ D^-1 eps
    ev = np.linalg.eigvalsh(P)
    P = P / ev.min()
    ev = ev / ev.min()
    res.rho = rho
    res.P = P.tolist()
    res.lambda_min, res.lambda_max = float(ev.min()), float(ev.max())
    res.kappa = float(ev.max() / ev.min())
    res.omega = w
    res.P_scaled = (Pt / np.linalg.eigvalsh(Pt).min()).tolist()
    res.kappa_scaled = kappa_t
    res.iss_gain = 4.0 / rho * res.kappa  # eq. 19
    res.beta_coefficient = math.sqrt(res.kappa)  # eq. 18
    res.beta_rate = rho / 4.0
    res.settling_time_bound_s = 3.0 * 4.0 / rho  # Section IV-B
    res.settling_time_bound_beta_s = 4.0 / rho * math.log(20.0 * math.sqrt(kappa_t))
    res.T0_min_s = res.settling_time_bound_s


def _fill_settling(res, gains, M_min, M_max, n_masses):
    n = max(2, int(n_masses))
    masses = np.unique(np.concatenate([np.linspace(M_min, M_max, n), [M_min, M_max]]))
    times = [settling_time_5pct(error_dynamics_matrix(gains, m)) for m in masses]
    i = int(np.argmax(times))
    res.settling_time_exact_s = float(times[i])
    res.settling_worst_mass_kg = float(masses[i])
    res.settling_vertices_s = {"M_min": float(times[0]), "M_max": float(times[-1])}


# ----------------------------------------------------------------------------- synthesis


@dataclass
class SynthesisResult:
    """Outcome of :func:`synthesize`: ``gains`` = [K_0, ..., K_p] and their :class:`AnalysisResult`.

    rho [1/s] is the wanted rate, rho_synth the (slightly larger) rate the SDP was posed at,
    Q_scaled the P^{-1} of the SDP in scaled coordinates.
    """

    p: int
    K_p: float
    M_min: float
    M_max: float
    rho: float
    rho_synth: float
    gains: list
    analysis: AnalysisResult
    Q_scaled: list = None

    def to_dict(self):
        d = jsonable({k: v for k, v in asdict(self).items() if k != "analysis"})
        d["analysis"] = self.analysis.to_dict()
        return d


def synthesize(p, K_p, M_min, M_max, rho, margin=1e-3, solver=None, n_masses=21):
    """Gains K_0..K_{p-1} that satisfy eq. 15 at the wanted rho over [M_min, M_max].

    Change of variables Q = P^{-1} > 0, Y = K Q with K = [K_0 .. K_{p-1}] (row): since
    A_i = A_0 - alpha_i e_p K (A_0 the shift matrix, e_p the last unit vector), the
    vertex conditions become  A_0 Q + Q A_0^T - alpha_i (e_p Y + Y^T e_p^T) + rho Q <= 0.
    Among the feasible (Q, Y) the SDP minimises kappa + ||Y~||_2 with I <= Q~ <= kappa I
    (scaled coordinates, time unit 1/rho, alpha~ = alpha/alpha_hi): a well-conditioned
    Lyapunov function and small gains.  It is posed at rho (1 + margin), so that the
    analysis of the rounded result still reaches rho.

    K_i >= 0 (i < p), which the paper requires, needs no constraint: eq. 15 with rho > 0
    makes each vertex matrix Hurwitz, and a Hurwitz companion polynomial
    s^p + alpha (K_{p-1} s^{p-1} + ... + K_0) has positive coefficients.  It is checked anyway.
    Without gain bounds the SDP is always feasible for rho > 0 (e.g. an LQR gain for
    A_0 + rho/2 I has gain margin [1/2, inf) with one Lyapunov function), so
    "infeasible" can only come from the solver.

    Parameters
    ----------
    p : int
        Number of integrators per axis, 1..5.
    K_p : float
        The fixed top gain [N s^p/m]; M_min + K_p > 0 is required.
    M_min, M_max : float
        Mass range [kg].
    rho : float
        Wanted decay rate of eq. 15 [1/s] (5 % settling bound 12/rho s).
    margin : float
        Relative over-design of rho.
    solver : str, optional
        cvxpy solver name (default CLARABEL).

    Returns
    -------
    SynthesisResult
        Verified: its analysis has rho_max >= rho.

    Raises
    ------
    ParameterError
        p outside 1..5, M_min + K_p <= 0, rho <= 0, bad masses.
    DesignInfeasible
        The SDP is infeasible, or the result does not pass the checks.
    SolverFailed
        The SDP solver failed.
    """
    import cvxpy as cp

    p = require_integer("p", p, 1)
    if p > MAX_P:
        raise ParameterError("p", p, f"an integer in [1, {MAX_P}] (the controller's range)")
    M_min, M_max = check_mass_range(M_min, M_max)
    K_p = float(K_p)
    if not math.isfinite(K_p) or not M_min + K_p > 0.0:
        raise ParameterError(f"K_{p}", K_p, f"> -M_min = {-M_min!r} (m + K_p > 0 for all m in [M_min, M_max])")
    rho = require_positive("rho", rho)
    margin = float(margin)
    rho_s = rho * (1.0 + margin)
    a_lo, a_hi = alpha_range(K_p, M_min, M_max)
    w = rho_s  # time unit 1/w
    A0 = np.diag(np.ones(p - 1), 1) if p > 1 else np.zeros((1, 1))
    e = np.zeros((p, 1))
    e[-1, 0] = 1.0
    Q = cp.Variable((p, p), symmetric=True)
    Y = cp.Variable((1, p))
    kappa = cp.Variable()
    eye = np.eye(p)
    cons = [Q >> eye, Q << kappa * eye]
    for a in (a_lo / a_hi, 1.0):
        M = A0 @ Q + Q @ A0.T - a * (e @ Y + Y.T @ e.T) + (rho_s / w) * Q
        cons.append(0.5 * (M + M.T) << 0)
    status = _solve(cp.Problem(cp.Minimize(kappa + cp.norm(Y, 2)), cons), solver)
    if status in _INFEASIBLE or Y.value is None:
        raise DesignInfeasible(
            f"infeasible: no gains K_0..K_{p - 1} satisfy eq. 15 at rho = {rho:g} 1/s over "
            f"[{M_min:g}, {M_max:g}] kg with K_{p} = {K_p:g} (solver status {status})"
        )
    Kt = (Y.value @ np.linalg.inv(Q.value)).ravel()  # gains in scaled coordinates, times alpha_hi
    gains = [float(Kt[j] * w ** (p - j) / a_hi) for j in range(p)] + [K_p]
    neg = [i for i, k in enumerate(gains[:-1]) if not k > 0.0]
    if neg:
        raise DesignInfeasible(
            f"infeasible: the synthesised gain K_{neg[0]} = {gains[neg[0]]:g} is not > 0 "
            "(the paper requires K_i >= 0 for i < p)"
        )
    analysis = analyze(gains, M_min, M_max, rho=rho, solver=solver, n_masses=n_masses)
    if not analysis.certified or analysis.rho_max < rho:
        raise DesignInfeasible(
            f"synthesis not verified: the analysis of the gains {gains} reaches rho_max = "
            f"{analysis.rho_max:.6g} 1/s < {rho:g} 1/s ({analysis.reason or 'numerical accuracy'})"
        )
    return SynthesisResult(
        p=p, K_p=K_p, M_min=M_min, M_max=M_max, rho=rho, rho_synth=rho_s, gains=gains,
        analysis=analysis, Q_scaled=Q.value.tolist(),
    )  # fmt: skip
