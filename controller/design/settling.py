"""Exact 5 % settling time of the estimator's error for a step in the human force.

For a constant mass m and a step F_H = U at t = 0 with the estimator at rest,
eq. 14 starts from eps(0) = (U, 0, ..., 0) (e = U - K_0 eta, and eta, ..., eta^(p-1)
are continuous), and v = 0 afterwards, so

    e(t) / U = e_1^T exp(A t) e_1.

The settling time is the last time |e(t)| >= 0.05 |U|.  It is found on a grid
that is guaranteed to reach past it (a Lyapunov bound on |eps(t)|), refined by
root finding between the last two grid points.
"""

import math

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov
from scipy.optimize import brentq

__all__ = ["step_error", "settling_time_5pct"]

_MAX_POINTS = 200_000


def step_error(A, t):
    """e(t)/U = e_1^T exp(A t) e_1 for times t [s] (array)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    return np.array([expm(A * ti)[0, 0] for ti in np.atleast_1d(t)])


def _modes(At):
    """(lambda, c) with e_1^T exp(A~ tau) e_1 = sum_k c_k exp(lambda_k tau), or None if A~ is nearly defective."""
    lam, V = np.linalg.eig(At)
    if np.linalg.cond(V) >= 1e6:
        return None
    return lam, V[0, :] * np.linalg.solve(V, np.eye(len(lam))[:, 0])


def _response(At, tau, modes):
    """e_1^T exp(A~ tau) e_1 on the even grid tau: modal sum, or exact stepping with expm."""
    if modes is not None:
        lam, c = modes
        return np.real(np.exp(np.outer(tau, lam)) @ c)
    step = expm(At * (tau[1] - tau[0]))
    x = np.zeros(At.shape[0])
    x[0] = 1.0
    e = np.empty(len(tau))
    for k in range(len(tau)):
        e[k] = x[0]
        x = step @ x
    return e


def settling_time_5pct(A, level=0.05):
    """Last time [s] at which |e_1^T exp(A t) e_1| >= level; inf if A is not Hurwitz.

    A is the error-dynamics matrix of eq. 14 for one constant mass.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    p = A.shape[0]
    ev = np.linalg.eigvals(A)
    sigma = -ev.real.max()
    if not sigma > 0.0:
        return math.inf
    w = float(np.abs(ev).max())
    # Scaled coordinates (time unit 1/w, eps~_k = e^(k)/w^k) for a well-conditioned Lyapunov bound.
    D = np.diag(w ** np.arange(p, dtype=float))
    At = np.linalg.solve(D, A @ D) / w
    s = 0.5 * sigma / w
    X = solve_continuous_lyapunov((At + s * np.eye(p)).T, -np.eye(p))
    ex = np.linalg.eigvalsh(0.5 * (X + X.T))
    # |eps~(tau)| <= sqrt(kappa_X) exp(-s tau) |eps~(0)|, |eps~(0)| = 1, and |e| <= |eps~|.
    tau_end = math.log(math.sqrt(ex.max() / ex.min()) / level) / s
    tau_end = max(tau_end, 1e-12)
    n = int(min(_MAX_POINTS, max(2000, 40.0 * tau_end)))  # >= 40 points per unit time 1/w
    tau = np.linspace(0.0, tau_end, n)
    modes = _modes(At)
    e = _response(At, tau, modes)
    above = np.nonzero(np.abs(e) >= level)[0]
    k = int(above[-1])
    if k == n - 1:
        return tau_end / w
    sign = math.copysign(1.0, e[k])

    def f(x):
        if modes is not None:
            value = float(np.real(np.exp(modes[0] * x) @ modes[1]))
        else:
            value = expm(At * x)[0, 0]
        return value - sign * level

    root = brentq(f, tau[k], tau[k + 1], xtol=1e-12 * max(1.0, tau_end))
    return root / w
