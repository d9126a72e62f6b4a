"""Gains whose sampled estimator loop is stable for several host delays at once (numpy, cvxpy).

The LMI synthesis (:func:`.lmi.synthesize`) certifies the continuous-time loop at a
decay rate rho; a host that applies the controller's output D steps late (Jacobi-like
hosts: D = 1) can destabilise the sampled loop that the controller actually closes
(:mod:`.sampling`).  :func:`synthesize_for_delays` keeps the LMI design and lowers
rho (down a log grid, then by bisection on log(rho)) to the largest value whose gains are stable at the
macro step h for every host delay asked for, over the whole mass range.
"""

import math
from dataclasses import dataclass

import numpy as np
from comanip.plant.validation import ParameterError, require_positive

from .lmi import DesignInfeasible, SynthesisResult, synthesize
from .sampling import _STABLE, SamplingResult, _delays, _inertias, _worst_radius, sample_analysis

__all__ = ["DelaySynthesisResult", "synthesize_for_delays", "stable_for_delays", "SCAN_FACTOR"]

SCAN_FACTOR = 0.8  # rho is lowered by this factor until the gains pass, then bisected


@dataclass
class DelaySynthesisResult:
    """The synthesis at the rho reached and the sampled analysis of its gains over the host delays."""

    rho_requested: float
    rho: float
    synthesis: SynthesisResult
    sampled: SamplingResult
    lowered: bool
    max_radius: float

    def to_dict(self):
        d = self.synthesis.to_dict()
        d["rho_requested"] = self.rho_requested
        d["rho_lowered"] = self.lowered
        d["max_radius"] = self.max_radius
        d["sampled"] = self.sampled.to_dict()
        return d


def stable_for_delays(gains, M_min, M_max, h, delay_steps=(0,), compensation=None, arm_inertia=0.0, n_masses=41,
                      max_radius=_STABLE):
    """True if the sampled loop's spectral radius is below ``max_radius`` at h for every host delay and mass."""
    pairs = _delays(delay_steps, compensation)
    inertias = _inertias(arm_inertia)
    masses = np.linspace(float(M_min), float(M_max), max(2, int(n_masses)))
    return all(_worst_radius(gains, m, h, inertias, D, Dh, float(M_min)) < max_radius
               for D, Dh in pairs for m in masses)


def synthesize_for_delays(p, K_p, M_min, M_max, rho, h, delay_steps=(0,), compensation=None, arm_inertia=0.0,
                          max_radius=0.99, rtol=1e-2, floor=1e-3, solver=None):
    """Gains of :func:`.lmi.synthesize` for the largest rho' <= rho stable at h for every host delay.

    Parameters
    ----------
    p, K_p, M_min, M_max, rho
        As for :func:`.lmi.synthesize` (rho the wanted decay rate [1/s]).
    h : float
        Macro step [s].
    delay_steps : int or sequence of int
        Host delays D [macro steps] the gains must tolerate (e.g. (0, 1, 2)).
    compensation : int, optional
        The controller's ``delay_steps`` setting D^ (default: D^ = D for each host delay).
    arm_inertia : float or sequence of float
        Cartesian arm inertia(s) Lambda [kg] (see :func:`.sampling.sample_analysis`).
    max_radius : float
        The spectral radius every delay must stay below (0.99: the error shrinks by 1 % per step at
        worst; 1 - 1e-12 asks for bare stability).
    rtol : float
        Relative resolution of rho' (bisection on log rho).
    floor : float
        rho' is not searched below floor * rho: DesignInfeasible then.

    Returns
    -------
    DelaySynthesisResult
    """
    h = require_positive("h", h)
    rho = require_positive("rho", rho)
    if not 0.0 < rtol < 1.0:
        raise ParameterError("rtol", rtol, "in (0, 1)")
    if not 0.0 < max_radius <= 1.0:
        raise ParameterError("max_radius", max_radius, "in (0, 1]")

    def attempt(r):
        s = synthesize(p, K_p, M_min, M_max, r, solver=solver)
        return s, stable_for_delays(s.gains, M_min, M_max, h, delay_steps, compensation, arm_inertia,
                                    max_radius=max_radius)

    best, ok = attempt(rho)
    lowered = not ok
    if not ok:
        # Down a log grid to the first rho that passes (small gains are slow: the radius tends to 1
        # as rho -> 0, so "stable" is a band of rho, not a half-line), then bisect up to its edge.
        hi, r = rho, rho
        while True:
            r *= SCAN_FACTOR
            if r < rho * floor:
                raise DesignInfeasible(
                    f"infeasible: for no rho in [{rho * floor:g}, {rho:g}] 1/s does the sampled loop's spectral "
                    f"radius stay below {max_radius:g} at h = {h:g} s for every host delay in "
                    f"{[D for D, _ in _delays(delay_steps, compensation)]} (lower the step or the top gain "
                    f"K_{p} = {K_p:g})")
            s, ok = attempt(r)
            if ok:
                best, lo = s, r
                break
            hi = r
        while math.log(hi / lo) > rtol:
            mid = math.sqrt(lo * hi)
            s, ok_mid = attempt(mid)
            if ok_mid:
                best, lo = s, mid
            else:
                hi = mid
    sampled = sample_analysis(best.gains, M_min, M_max, h, arm_inertia=arm_inertia, delay_steps=delay_steps,
                              compensation=compensation)
    return DelaySynthesisResult(rho_requested=rho, rho=best.rho, synthesis=best, sampled=sampled, lowered=lowered,
                                max_radius=max_radius)
