"""Human-force estimator of eqs. 10-13: a chain of p integrators per Cartesian axis.

With eta^(p) := J^{-T} P_M (eq. 10's left side per unit mass, i.e. the load's
Cartesian acceleration), the robot applies

    F_hat = -sum_{i=0..p} K_i eta^(i)          (eq. 11)

so that m eta^(p) = F_hat + F_H and, for m + K_p > 0 and the LMIs of eq. 15,
F_hat_H = K_0 eta -> F_H (Corollary 1).  Sampled form at macro step h [s]: the
chain integrates the measured eta^(p) from the top down, each integrator taking
its input's newest value:  eta^(i)_k = eta^(i)_{k-1} + h eta^(i+1)_k.
"""

__all__ = ["IntegratorChainEstimator", "psi"]


def psi(T, T0, Phi):
    """Amplification-phase scaling Psi = (Phi T + T0) / (T - T0) of eq. 31 (T, T0 in s)."""
    return (Phi * T + T0) / (T - T0)


class IntegratorChainEstimator:
    """One axis of eqs. 11-13 for any p >= 1; gains = [K_0, ..., K_p] (validated by the caller).

    State: ``eta`` = [eta, eta', ..., eta^(p-1)] (a list, updated in place).
    """

    def __init__(self, gains, h):
        self.gains = tuple(float(k) for k in gains)
        self.p = len(self.gains) - 1
        self.h = h
        if self.p == 1:  # the paper's chain: one integrator, written out
            self.update = self._update_one
        self.reset()

    def reset(self, eta=None):
        """States (eta, eta', ..., eta^(p-1)); zero unless given."""
        self.eta = [0.0] * self.p if eta is None else [float(v) for v in eta]

    @property
    def estimate(self):
        """F_hat_H = K_0 eta [N]."""
        return self.gains[0] * self.eta[0]

    def update(self, top):
        """Integrate eta^(p) = ``top`` [m/s^2] over one step; return the force F_hat [N] of eq. 11."""
        eta, h, K = self.eta, self.h, self.gains
        p = self.p
        higher = top
        force = -K[p] * top
        for i in range(p - 1, -1, -1):
            higher = eta[i] + h * higher
            eta[i] = higher
            force -= K[i] * higher
        return force

    def _update_one(self, top):
        """``update`` for p = 1: eta_k = eta_{k-1} + h eta'_k, F_hat = -K_1 eta' - K_0 eta."""
        eta = self.eta
        K0, K1 = self.gains
        e = eta[0] + self.h * top
        eta[0] = e
        return -K1 * top - K0 * e

    def force_stale(self, top):
        """F_hat of eq. 11 with the chain frozen and eta^(p) = ``top`` [m/s^2] (not integrated) [N]."""
        total = 0.0
        for K, e in zip(self.gains, self.eta):  # K_0 .. K_{p-1}
            total += K * e
        return -self.gains[-1] * top - total

    def force_frozen(self):
        """F_hat of eq. 11 with the chain frozen and eta^(p) taken as 0 [N]."""
        total = 0.0
        for K, e in zip(self.gains, self.eta):  # K_0 .. K_{p-1}
            total += K * e
        return -total
