"""``comanip design certify``: one quadratic Lyapunov function for every cycle-wise sequence of loads (and gains).

The numerics on matrices whose answer is known by construction; the loop's certificates against the
project's own nonlinear loop (floquet.CycleLoop, the in-process closed loop's body) and the paper
scenario in the in-process closed loop; the command through the CLI.
"""

import json

import numpy as np
import pytest
import scipy.linalg as sla
from comanip.controller.design.certify import certify, common_lyapunov, dwell_time, p_norm
from comanip.controller.design.floquet import CycleLoop, LoopSpec, monodromy
from comanip.controller.design.switching import (
    CycleSequenceMass,
    simulate_switching,
    with_point,
    worst_periodic_switching,
)
from comanip.orchestrator.cli import main
from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
from comanip.orchestrator.cosim.metrics import mode_metrics
from comanip.orchestrator.sweep.classes import STABLE, point_class
from comanip.plant.integrator import ArmPlant
from comanip.plant.mass_laws import ExponentialMass

T = 0.01  # the paper's cycle [s]
JORDAN = [0.9 * np.array([[1.0, 1.0], [0.0, 1.0]]), 0.9 * np.array([[1.0, 0.0], [1.0, 1.0]])]  # each Schur stable


def test_the_p_norm_is_the_largest_generalised_eigenvalue():
    rng = np.random.default_rng(3)
    M = rng.normal(size=(5, 5))
    X = rng.normal(size=(5, 5))
    P = X @ X.T + 0.1 * np.eye(5)
    assert p_norm(P, M) == pytest.approx(np.sqrt(sla.eigh(M.T @ P @ M, P, eigvals_only=True).max()), rel=1e-10)


def test_a_common_lyapunov_function_is_found_where_one_exists_by_construction():
    rng = np.random.default_rng(4)
    Tm = rng.normal(size=(4, 4)) + 3 * np.eye(4)  # in z = Tm x every matrix is 0.9 x a rotation: P = Tm^T Tm
    mats = [np.linalg.solve(Tm, 0.9 * np.linalg.qr(rng.normal(size=(4, 4)))[0] @ Tm) for _ in range(3)]
    P, rho = common_lyapunov(mats)
    assert np.linalg.eigvalsh(P).min() == pytest.approx(1.0)
    assert rho == pytest.approx(0.9, abs=0.1 / 2**12)  # the spectral radius (no P does better), to the bisection
    assert max(p_norm(P, M) for M in mats) == pytest.approx(rho)


def test_where_a_switching_grows_there_is_no_certificate_but_a_dwell_time():
    assert common_lyapunov(JORDAN) == (None, None)
    w = worst_periodic_switching(JORDAN, [(1.0, None), (2.0, None)], max_length=6, square_waves_to=6)
    assert w.grows and w.period == 2  # rho(A_2 A_1)^(1/2) = 0.9 sqrt((3 + sqrt 5)/2)
    assert w.growth_per_cycle == pytest.approx(0.9 * np.sqrt((3 + np.sqrt(5)) / 2))
    tau, cross = dwell_time(JORDAN, tau_max=200)
    R = [np.linalg.cholesky(sla.solve_discrete_lyapunov(M.T, np.eye(2))).T for M in JORDAN]

    def worst(t):
        return max(np.linalg.norm(R[j] @ np.linalg.matrix_power(JORDAN[i], t) @ np.linalg.inv(R[i]), 2)
                   for i in range(2) for j in range(2))

    assert worst(tau) == pytest.approx(cross) and cross < 1 <= worst(tau - 1)
    x = np.array([1.0, 1.0])
    for _ in range(20):  # a square wave that dwells tau cycles at each: it decays
        x = np.linalg.matrix_power(JORDAN[1], tau) @ np.linalg.matrix_power(JORDAN[0], tau) @ x
    assert np.linalg.norm(x) < 1e-3


def _live(spec, cert):
    return np.array([name in cert.states for name, *_ in CycleLoop(spec).layout()])


def _paper_scenario_class(law, stop_time=2.0):
    """The sweep's class of the paper scenario (the operator's move) with the load ``law``, in process."""
    try:
        r = simulate_closed_loop({}, stop_time=stop_time, plant=ArmPlant(mass_law=law))
    except ArithmeticError:
        return "diverged"
    return point_class("ok", mode_metrics(r, T, 0.005, 100.0))


def test_a_certified_range_contracts_the_nonlinear_loop_along_adversarial_sequences():
    spec, lo, hi = LoopSpec(m=20.0), 20.0, 21.0
    c = certify(spec, (lo, hi), n_mass=3)
    assert c.certified and c.spectral_radius_max <= c.rho_grid <= c.rho_check <= c.rho_bound < 1
    P, live = np.array(c.P), _live(spec, c)
    rng = np.random.default_rng(5)
    sequences = {
        "ends": [(lo, None), (hi, None)],
        "random": [(float(m), None) for m in rng.uniform(lo, hi, 40)],
        "exponential, 10x the paper's rate": [(lo + (hi - lo) * np.exp(-k * T / 0.2), None) for k in range(40)],
    }
    for name, seq in sequences.items():
        rows, fault = simulate_switching(spec, seq, 40, perturbation=1e-2)
        V = np.array([x[live] @ P @ x[live] for x in rows])
        assert fault is None and (V[1:] / V[:-1]).max() <= c.rho_bound ** 2, name  # V falls every cycle
    laws = {"ends": CycleSequenceMass([lo, hi], T), "random": CycleSequenceMass(rng.uniform(lo, hi, 200), T),
            "exponential, 10x the paper's rate": ExponentialMass(lo, hi - lo, 0.2)}
    for name, law in laws.items():
        assert _paper_scenario_class(law) == STABLE, name


def test_an_uncertified_range_shows_a_switching_that_grows_in_the_nonlinear_loop():
    spec = LoopSpec(m=10.0)
    c = certify(spec, (10.0, 50.0), n_mass=3, sub_ranges=False)
    assert c.verdict == "not certified" and c.rho_grid is None and c.spectral_radius_max < 1  # each mass stable
    w = c.worst_switching
    assert w["grows"] and w["growth_per_cycle"] > 1.02
    seq = [(p["mass_kg"], p["human_K"]) for p in w["sequence"]]
    rows, fault = simulate_switching(spec, seq, 60, perturbation=1e-3)
    n = np.linalg.norm(rows, axis=1)
    assert fault is None and (n[60] / n[20]) ** (1 / 40) == pytest.approx(w["growth_per_cycle"], abs=0.005)
    assert _paper_scenario_class(CycleSequenceMass([m for m, _ in seq], T)) != STABLE  # the operator's move too
    tau = c.dwell_time_cycles  # and a square wave that dwells tau cycles at each end decays
    assert tau is not None and c.dwell_cross_norm < 1
    rows, fault = simulate_switching(spec, [(10.0, None)] * tau + [(50.0, None)] * tau, 8 * tau, perturbation=1e-3)
    n = np.linalg.norm(rows, axis=1)
    assert fault is None and n[-1] < 0.2 * n[2 * tau]


@pytest.mark.slow
def test_the_largest_certified_sub_ranges_are_certified_and_end_inside():
    spec = LoopSpec(m=20.0)
    c = certify(spec, (20.0, 30.0), n_mass=3, dwell=False, tol=1.0)
    assert not c.certified and c.sub_range_keeping_lo is not None and c.sub_range_keeping_hi is not None
    assert c.sub_range_keeping_lo[0] == 20.0 and 20.0 < c.sub_range_keeping_lo[1] < 30.0 - 1.0
    assert c.sub_range_keeping_hi[1] == 30.0 and 20.0 + 1.0 < c.sub_range_keeping_hi[0] < 30.0
    assert certify(spec, c.sub_range_keeping_lo, n_mass=3, sub_ranges=False, dwell=False).certified
    assert certify(spec, c.sub_range_keeping_hi, n_mass=3, sub_ranges=False, dwell=False).certified


def test_a_human_gain_range_switches_the_human_too():
    spec, masses, gains = LoopSpec(m=20.0), (20.0, 21.0), (490.0, 510.0)
    c = certify(spec, masses, gains, n_mass=3, n_gain=2, sub_ranges=False, dwell=False)
    assert c.rho_check is not None and c.rho_check < 1 and c.lipschitz_gain > 0
    P, live = np.array(c.P), _live(spec, c)
    corners = [(m, K) for m in masses for K in gains]
    rows, fault = simulate_switching(spec, corners, 40, perturbation=1e-2)
    V = np.array([x[live] @ P @ x[live] for x in rows])
    assert fault is None and (V[1:] / V[:-1]).max() <= c.rho_check ** 2 * (1 + 1e-3)


def test_a_range_of_the_humans_zero_time_is_certified_and_the_human_honours_it_per_cycle():
    spec, masses, zeros = LoopSpec(m=20.0), (20.0, 21.0), (0.98, 1.02)  # T_z [s] of H(s) = K (T_z s + 1)/(T_p s + 1)
    c = certify(spec, masses, human_tz_range=zeros, n_mass=3, sub_ranges=False, dwell=False)
    assert c.certified and c.rho_check <= c.rho_bound < 1 and c.lipschitz_tz > 0 and c.lipschitz_tp is None
    assert c.grid_tz == list(zeros) and len(c.check_points) == 5 * 3 and len(c.check_points[0]) == 6
    P, live = np.array(c.P), _live(spec, c)
    corners = [(m, None, tz, None) for m in masses for tz in zeros]  # the human's zero switches every cycle
    rows, fault = simulate_switching(spec, corners, 40, perturbation=1e-2)
    V = np.array([x[live] @ P @ x[live] for x in rows])
    assert fault is None and (V[1:] / V[:-1]).max() <= c.rho_bound ** 2  # V falls every cycle
    for k in range(4):  # each cycle of the nonlinear loop is the linearisation at that cycle's T_z, not another's
        m, _, tz, _ = corners[k]
        own, other = (monodromy(with_point(spec, m, T_z=z)).live_matrix @ rows[k][live] for z in (tz, 1.0))
        assert np.linalg.norm(rows[k + 1][live] - own) < 1e-3 * np.linalg.norm(own - other)


def test_a_wide_range_of_the_humans_pole_time_shows_a_switching_that_grows_in_the_nonlinear_loop():
    spec = LoopSpec(m=20.0)
    c = certify(spec, (20.0, 21.0), human_tp_range=(0.05, 0.2), n_mass=2, sub_ranges=False, dwell=False)
    assert not c.certified and c.spectral_radius_max < 1  # every constant (m, T_p) is stable
    w = c.worst_switching
    assert w["grows"] and {p["human_T_p_s"] for p in w["sequence"]} == {0.05, 0.2}
    seq = [(p["mass_kg"], p["human_K"], p["human_T_z_s"], p["human_T_p_s"]) for p in w["sequence"]]
    L = len(seq)
    rows, fault = simulate_switching(spec, seq, 12 * L, perturbation=1e-4)
    n = np.linalg.norm(rows, axis=1)
    assert fault is None and (n[12 * L] / n[4 * L]) ** (1 / (8 * L)) == pytest.approx(w["growth_per_cycle"], abs=0.005)


def test_design_certify_takes_the_humans_pole_time_as_a_range(capsys):
    args = ["design", "certify", "--mass-range", "20", "21", "--grid", "3", "--human-tp-range", "0.098", "0.102"]
    assert main(args + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["certified"] and d["human_tp_range"] == [0.098, 0.102] and d["grid_tp"] == [0.098, 0.102]
    assert d["lipschitz_tp"] > 0 and d["rho_check"] < d["rho_bound"] < 1 and d["human_tz_range"] is None
    assert {row[3] for row in d["check_points"]} == {0.098, 0.1, 0.102} and d["check_points"][0][1:3] == [None, None]
    assert main(args + ["--set", "Human.T_p=0.1"]) == 2
    err = capsys.readouterr().err
    assert "Human.T_p and --human-tp-range" in err and len(err.strip().splitlines()) == 1
    for bad, flag in ((["--human-tp-range", "0", "0.1"], "--human-tp-range 0 0.1"),
                      (["--human-tz-range", "1.5", "0.5"], "--human-tz-range 1.5 0.5"),
                      (["--human-tz-range", "0.5", "1.5", "--tz-grid", "1"], "--tz-grid")):
        assert main(["design", "certify", "--mass-range", "20", "21", *bad]) == 2
        err = capsys.readouterr().err
        assert flag in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_design_certify_answers_in_json_and_by_exit_status(capsys):
    assert main(["design", "certify", "--mass-range", "20", "21", "--grid", "3", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["certified"] and d["verdict"] == "certified" and d["rho_bound"] < 1 and d["h_s"] == 1e-4
    P = np.array(d["P"])
    assert np.allclose(P, P.T) and np.linalg.eigvalsh(P).min() == pytest.approx(1.0)
    assert len(P) == len(d["states"]) and d["pose_rad"] and d["claims"]
    assert len(d["check_points"]) == 5 and max(n for *_, n in d["check_points"]) == d["rho_check"]
    assert main(["design", "certify", "--mass-range", "10", "50", "--grid", "3", "--no-search"]) == 1
    out = capsys.readouterr().out
    assert "NOT CERTIFIED" in out and "it GROWS: no certificate exists" in out
    assert main(["design", "certify", "--mass-range", "20", "10"]) == 2
    assert "expected 0 < MLO < MHI" in capsys.readouterr().err
    assert main(["design", "certify", "--mass-range", "10", "20", "--set", "Plant.m_final=20"]) == 2
    err = capsys.readouterr().err
    assert "Plant.m_final" in err and len(err.strip().splitlines()) == 1


def _cosimulated_class(law, stop_time=2.0):
    """The sweep's class of the paper scenario co-simulated (the Plant, Human and Controller FMUs) with ``law``."""
    from comanip.orchestrator.errors import DIVERGED, SimulationError

    import comanip

    try:
        outcome = comanip.simulate(parameters=law, stop_time=stop_time)
    except SimulationError as exc:  # a fault of the loop (the controller's bound) stops the run
        assert exc.kind == DIVERGED, exc
        return "diverged"
    return point_class("ok", outcome.metrics["es"])


@pytest.mark.slow
def test_the_co_simulation_with_the_plants_square_wave_agrees():
    start = {"Plant.m_law": 1, "Plant.m_start": 0.5e-4}  # the switches half a step off the sample times
    # certified [20, 21] kg: the square wave that switches every cycle, and 10x the paper's exponential
    assert _cosimulated_class(start | {"Plant.m_a": 20.0, "Plant.m_b": 21.0, "Plant.m_period": 2 * T}) == STABLE
    assert _cosimulated_class({"Plant.m_final": 20.0, "Plant.m_delta": 1.0, "Plant.m_tau": 0.2}) == STABLE
    table = {"Plant.m_law": 2, "Plant.m_points": 8}  # random masses every 0.25 s, linear in between
    for k, m in enumerate(np.random.default_rng(6).uniform(20.0, 21.0, 8)):
        table |= {f"Plant.m_t{k}": 0.25 * k, f"Plant.m_m{k}": float(m)}
    assert _cosimulated_class(table) == STABLE
    # [10, 50] kg is not: 5 cycles at each end grows in the linearisation, and the co-simulated loop leaves stable
    A, B = (monodromy(LoopSpec(m=m)).live_matrix for m in (10.0, 50.0))
    product = np.linalg.matrix_power(B, 5) @ np.linalg.matrix_power(A, 5)
    assert np.abs(np.linalg.eigvals(product)).max() ** (1 / 10) > 1.02
    assert _cosimulated_class(start | {"Plant.m_a": 10.0, "Plant.m_b": 50.0, "Plant.m_period": 10 * T}) != STABLE
