"""The native C twins in our master equal the pythonfmu FMUs bit for bit (issue 30, item 3; docs/native-twins.md).

Whole co-simulations through ``comanip.simulate``: the paper scenario in both modes and both schemes over its
10 s; a mixed system (the native controller beside the pythonfmu plant and human); and 20 scenarios drawn
(seeded) around the paper's values — every model parameter within +-50 %, the mass law, Phi, the gains, T and
T0 on the step grid — 10 s each where ``comanip design floquet``'s radius at the lightest load is below 1,
shorter otherwise.  On x86_64 Linux (glibc: the same sin, cos and exp as CPython's math) every recorded
value of every step is the same double; a run that fails fails the same way.
"""

import math
import platform

import numpy as np
import pytest
from comanip.orchestrator.errors import SimulationError, UserError

pytestmark = pytest.mark.skipif(platform.machine() != "x86_64" or not platform.system() == "Linux",
                                reason="bit-for-bit equality is promised on x86_64 Linux (glibc's libm)")

H = 1e-4
SCENARIOS = 20


@pytest.fixture(scope="module")
def native_fmus():
    from comanip.orchestrator.native_build import native_fmu_paths

    return native_fmu_paths()


def _outcome(native, **kwargs):
    """(names, data) of each mode of one run, or the one-line error it ended with."""
    import comanip

    try:
        outcome = comanip.simulate(native=native, **kwargs)
    except (SimulationError, UserError) as exc:
        return ("error", type(exc).__name__, str(exc))
    return {mode: (tuple(r.names), r.data) for mode, r in outcome.results.items()}


def _assert_same_bits(python, native, label):
    if isinstance(python, tuple) or isinstance(native, tuple):
        assert python == native, f"{label}: the runs ended differently:\n  pythonfmu {python}\n  native    {native}"
        return
    assert python.keys() == native.keys()
    for mode in python:
        (names_p, data_p), (names_n, data_n) = python[mode], native[mode]
        assert names_p == names_n, label
        assert data_p.shape == data_n.shape, f"{label} {mode}: {data_p.shape} rows vs {data_n.shape}"
        same = data_p.view(np.uint64) == data_n.view(np.uint64)  # the same bits (NaN included)
        if not same.all():
            row, col = np.argwhere(~same)[0]
            raise AssertionError(f"{label} {mode}: first difference at t = {data_p[row, 0]!r} s in {names_p[col]}: "
                                 f"{data_p[row, col]!r} (pythonfmu) vs {data_n[row, col]!r} (native)")


@pytest.mark.slow  # the whole 10 s, both modes, twice per scheme (the mixed system below runs 2 s by default)
@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_the_paper_scenario_in_both_modes_over_10_s_is_bit_for_bit_the_pythonfmu_run(native_fmus, scheme):
    python = _outcome(False, mode="both", scheme=scheme)
    native = _outcome(True, mode="both", scheme=scheme)
    assert not isinstance(python, tuple), python
    assert python["es"][1].shape[0] == 100_001  # t_0 .. t_N: the whole 10 s
    _assert_same_bits(python, native, f"paper scenario, {scheme}")


def test_a_mixed_system_native_controller_pythonfmu_plant_and_human_is_bit_for_bit_the_same(native_fmus):
    python = _outcome(False, mode="es", stop_time=2.0)
    mixed = _outcome(["Controller"], mode="es", stop_time=2.0)
    _assert_same_bits(python, mixed, "native Controller only")


def _drawn_scenario(rng):
    """Flat parameters around the paper's values: each within +-50 %, T and T0 whole numbers of h, T0 < T."""
    from comanip.controller.parameters import CONTROLLER_PARAMETERS
    from comanip.plant.parameters import HUMAN_PARAMETERS, PLANT_PARAMETERS

    def around(v):
        return float(v * rng.uniform(0.5, 1.5))

    params = {}
    for name in ("l1", "l2", "m1", "m2", "J1", "J2", "m_final", "m_delta", "m_tau"):
        params[f"Plant.{name}"] = around(PLANT_PARAMETERS[name][0])
    for name in ("K", "T_z", "T_p", "F_max", "dx_d", "dy_d", "t_move"):
        params[f"Human.{name}"] = around(HUMAN_PARAMETERS[name][0])
    for name in ("l1", "l2", "m1", "m2", "J1", "J2", "Phi", "K_0", "K_1"):
        params[f"Controller.{name}"] = around(CONTROLLER_PARAMETERS[name][0])
    n_T = int(rng.integers(50, 151))  # T = 5 .. 15 ms on the step grid
    params["Controller.T"] = n_T * H
    params["Controller.T0"] = int(rng.integers(max(2, n_T // 4), n_T * 3 // 4 + 1)) * H
    return params


def _lightest_load_radius(params, scheme):
    """The floquet radius (``comanip design floquet``) at the scenario's lightest load, or inf if it has none."""
    from comanip.controller.design.floquet import LoopSpec, spectral_radius

    m = min(params["Plant.m_final"], params["Plant.m_final"] + params["Plant.m_delta"])
    D = 1 if scheme == "jacobi" else 0
    try:
        return spectral_radius(LoopSpec(m=m, D=D, D_hat=D, parameters=params))
    except (ArithmeticError, ValueError):
        return math.inf


@pytest.mark.slow
@pytest.mark.parametrize("index", range(SCENARIOS))
def test_twenty_drawn_scenarios_are_bit_for_bit_the_pythonfmu_runs(native_fmus, index):
    rng = np.random.default_rng(20261224 + index)
    params = _drawn_scenario(rng)
    scheme = "jacobi" if index % 2 else "gauss-seidel"
    mode = "baseline" if index % 5 == 4 else "es"
    stable = _lightest_load_radius(params, scheme) < 1.0
    stop = 10.0 if stable else 1.0
    kwargs = dict(mode=mode, scheme=scheme, stop_time=stop, parameters=params)
    _assert_same_bits(_outcome(False, **kwargs), _outcome(True, **kwargs),
                      f"scenario {index} ({'stable' if stable else 'not certified'}, {scheme}, {mode}, {stop} s)")
