"""Design tools for the estimator and the cycle (numpy, scipy, cvxpy): never imported by FMU-side code.

* :mod:`.lmi` -- Theorem 2 (eq. 15): certify gains over a mass range (largest rho, P, the
  ISS gain of eq. 19, the settling bound 3*4/rho) and synthesise gains for a wanted rho;
* :mod:`.settling` -- exact 5 % settling time of the estimation error (constant mass);
* :mod:`.sampling` -- stability of the sampled-data estimator loop as controller/controller.py
  runs it at the macro step h (spectral radius over mass and h), with the host's delay;
* :mod:`.delays` -- LMI gains lowered to the largest rho stable for several host delays at once;
* :mod:`.cycle` -- choosing T and T0, Psi of eq. 31, with a warning for every rule broken;
* :mod:`.loop_matrices` -- the complete sampled loop's step matrices, one-cycle monodromy and radius
  (numpy) at given h, T, T0, Phi, gains, D, D^, s, mass and human, and its ``control.StateSpace``
  objects (python-control, the optional extra ``control``): docs/design-api.md.

cvxpy and matplotlib are imported only inside the functions that need them, and each module only when
one of its names is first used (``design.jsonable`` alone needs numpy).
"""

import importlib

# name -> its module: imported when first used, so that ``design.jsonable`` (metrics.json) costs no scipy/cvxpy
_WHERE = {
    "CycleResult": "cycle", "cycle_check": "cycle",
    "DelaySynthesisResult": "delays", "stable_for_delays": "delays", "synthesize_for_delays": "delays",
    "AnalysisResult": "lmi", "DesignInfeasible": "lmi", "SolverFailed": "lmi", "SynthesisResult": "lmi",
    "alpha_range": "lmi", "analyze": "lmi", "error_dynamics_matrix": "lmi", "lmi_residual": "lmi",
    "synthesize": "lmi", "vertex_matrices": "lmi",
    "SamplingResult": "sampling", "cartesian_arm_inertia": "sampling", "loop_matrix": "sampling",
    "plot_spectral_radius": "sampling", "sample_analysis": "sampling", "spectral_radius": "sampling",
    "spectral_radius_grid": "sampling",
    "settling_time_5pct": "settling", "step_error": "settling",
    "ControlMissing": "loop_matrices", "LoopMatrices": "loop_matrices", "cycle_matrices": "loop_matrices",
    "cycle_state_space": "loop_matrices", "loop_spec": "loop_matrices", "spectral_radius_of": "loop_matrices",
    "step_matrices": "loop_matrices", "step_state_spaces": "loop_matrices",
}


def __getattr__(name):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


__all__ = [
    "ControlMissing",
    "LoopMatrices",
    "cycle_matrices",
    "cycle_state_space",
    "loop_spec",
    "spectral_radius_of",
    "step_matrices",
    "step_state_spaces",
    "AnalysisResult",
    "CycleResult",
    "DelaySynthesisResult",
    "DesignInfeasible",
    "SamplingResult",
    "SolverFailed",
    "SynthesisResult",
    "alpha_range",
    "analyze",
    "cartesian_arm_inertia",
    "cycle_check",
    "error_dynamics_matrix",
    "lmi_residual",
    "loop_matrix",
    "plot_spectral_radius",
    "sample_analysis",
    "settling_time_5pct",
    "spectral_radius",
    "spectral_radius_grid",
    "stable_for_delays",
    "step_error",
    "synthesize",
    "synthesize_for_delays",
    "vertex_matrices",
]
