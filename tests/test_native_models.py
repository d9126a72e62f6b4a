"""The C twins of the models (plant/c, controller/c) against the Python models: equal bits, equal faults.

Hypothesis draws parameters around the paper's values (within +-50 % and beyond, some invalid), states and input
sequences; each C model (tests/native_models.py) and its Python twin run the same calls, and every output of every
step must be the same double bit for bit (``struct``-packed), every failure the same fault with the same message,
and the state the step leaves the same.  Python's repr/format of floats, which the models' messages use, is
checked against cm_repr/cm_format_g over random doubles of all exponents and the edge cases.
"""

import math
import random
import struct

import pytest
from comanip.controller.controller import EstimateScaleController
from comanip.controller.parameters import CONTROLLER_PARAMETERS, controller_params
from comanip.plant.faults import FAULT_FAILED, FAULTS
from comanip.plant.parameters import HUMAN_PARAMETERS, MAX_MASS_POINTS, PLANT_PARAMETERS, make_human, make_plant
from comanip.plant.validation import require_multiple_of_step
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from tests.native_models import (
    NativeController,
    NativeFault,
    NativeHuman,
    NativePlant,
    format_g_c,
    load,
    repr_c,
    repr_int_c,
    require_multiple_of_step_c,
)

INF, NAN = math.inf, math.nan
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="session")
def lib(request, tmp_path_factory):
    """The models' C library, compiled once per content of the sources into pytest's cache (else a tmp folder)."""
    cache = getattr(request.config, "cache", None)  # None with -p no:cacheprovider
    return load(cache.mkdir("native-models") if cache is not None else tmp_path_factory.mktemp("native-models"))


def bits(values):
    """The doubles' bit patterns (an int 0/1 phase as the double the FMU publishes); every NaN is "nan".

    Which of two NaN operands x86 passes on (their signs, payloads) follows the order the compiler puts the
    operands of a commutative + or * in, which C does not fix; the FMUs refuse non-finite inputs, and the only NaN
    the models then make is the one default NaN of an invalid operation (inf - inf, 0 * inf).
    """
    return tuple(b"nan" if math.isnan(v) else struct.pack("<d", float(v)) for v in values)


def exact(values):
    """``values`` with each float as its bits (bits()), the rest as they are: for == of constants tuples."""
    return tuple(bits([v])[0] if isinstance(v, float) else v for v in values)


def outcome(call, *args):
    """("ok", result) or ("fault", the fault's name, the exception's message) of call(*args), Python's or C's."""
    try:
        return ("ok", call(*args))
    except NativeFault as exc:
        return ("fault", exc.fault, str(exc))
    except (ArithmeticError, ValueError) as exc:  # the models' exceptions and Python's own (math, round)
        fault = getattr(exc, "fault", None)
        return ("fault", fault if fault in FAULTS else FAULT_FAILED, str(exc))


def same(py, c, what=None):
    """Assert that two outcomes are equal: the same fault and message, or results of equal bits (``what``: the
    call, named in hypothesis' statistics with its outcome)."""
    if what is not None:
        event(f"{what}: {py[1] if py[0] == 'fault' else 'ok'}")
    assert py[0] == c[0], (py, c)
    if py[0] == "fault":
        assert py[1:] == c[1:]
    elif isinstance(py[1], (tuple, int, float)):  # outputs (a model object compares by its state, elsewhere)
        values = py[1] if isinstance(py[1], tuple) else (py[1],)
        assert bits(values) == bits(c[1] if isinstance(c[1], tuple) else (c[1],)), (py[1], c[1])
        assert type(py[1]) is type(c[1]) or isinstance(py[1], tuple)


# --- strategies ----------------------------------------------------------------------------------------------------

WILD = st.sampled_from([0.0, -0.0, INF, -INF, NAN, 1e300, -1e300, 5e-324, 1e154])


def mostly(strategy, rarely=WILD):
    """``strategy``, and one time in eight ``rarely``."""
    return st.one_of(*[strategy] * 7, rarely)


def around(x):
    """A float within +-50 % of x, or within a factor of 100 (x != 0)."""
    lo, hi = sorted((0.5 * x, 1.5 * x))
    far_lo, far_hi = sorted((0.01 * x, 100.0 * x))
    return st.one_of(st.floats(lo, hi), st.floats(lo, hi), st.floats(far_lo, far_hi))


def spoilt(values, bad):
    """``values``, one time in four with one entry replaced by a bad value: (name, value) from ``bad``."""
    return st.tuples(values, st.sampled_from([False, False, False, True]), bad).map(
        lambda drawn: {**drawn[0], drawn[2][0]: drawn[2][1]} if drawn[1] else drawn[0])


def bad_real(names):
    return st.tuples(st.sampled_from(names), st.one_of(WILD, st.floats(-10.0, 0.0)))


ARM = ("l1", "l2", "m1", "m2", "J1", "J2")
POINTS = range(MAX_MASS_POINTS)


def table(start, gaps, masses):
    """The table law's breakpoints m_t0:m_m0 ..: times from ``start`` [s] on by ``gaps`` [s], ``masses`` [kg]."""
    times = [start]
    for gap in gaps:
        times.append(times[-1] + gap)
    return {**{f"m_t{k}": times[k] for k in POINTS}, **{f"m_m{k}": masses[k] for k in POINTS}}


MASS_TABLES = st.builds(table, st.one_of(st.just(0.0), st.floats(0.0, 2.0)),
                        st.lists(st.one_of(st.floats(1e-4, 2.0), st.floats(1e-9, 1e-3)), min_size=7, max_size=7),
                        st.lists(st.one_of(around(30.0), st.just(10.0)), min_size=8, max_size=8))
PLANT_VALUES = spoilt(
    st.tuples(st.fixed_dictionaries({
        **{name: around(PLANT_PARAMETERS[name][0]) for name in ARM},
        "q1_0": st.floats(-4.0, 4.0), "q2_0": st.floats(-4.0, 4.0),
        "m_final": around(10.0), "m_delta": st.one_of(around(40.0), st.just(0.0), st.floats(-9.0, 0.0)),
        "m_tau": around(2.0), "substeps": st.sampled_from([1, 1, 1, 2, 3, 7]),
        "m_law": st.sampled_from([0, 0, 1, 2, 2]), "m_a": around(50.0), "m_b": around(10.0),
        "m_period": st.one_of(around(0.02), around(1.0), st.sampled_from([2e-4, 0.04])),
        "m_start": st.one_of(st.just(0.0), st.floats(-2.0, 2.0)), "m_points": st.integers(1, MAX_MASS_POINTS),
    }), MASS_TABLES).map(lambda drawn: {**drawn[0], **drawn[1]}),
    st.one_of(bad_real(ARM + ("q1_0", "q2_0", "m_final", "m_delta", "m_tau", "m_a", "m_b", "m_period", "m_start")
                       + tuple(f"m_{x}{k}" for x in "tm" for k in POINTS)),
              st.tuples(st.just("m_delta"), st.floats(-1e3, -10.0)),
              st.tuples(st.sampled_from([f"m_t{k}" for k in POINTS[1:]]), st.floats(0.0, 1.0)),  # not increasing
              st.tuples(st.sampled_from(["m_law", "m_points"]), st.sampled_from([-1, 0, 3, 9, 2**31 - 1])),
              st.tuples(st.just("substeps"), st.sampled_from([0, -1, 1001, 2**31 - 1]))))
PLANT_STATES = st.one_of(
    st.none(),
    st.tuples(st.floats(-7.0, 7.0), st.floats(-7.0, 7.0), st.floats(-10.0, 10.0), st.floats(-10.0, 10.0)),
    st.tuples(st.floats(-7.0, 7.0), st.floats(-7.0, 7.0), st.floats(-10.0, 10.0), st.floats(-10.0, 10.0)),
    st.tuples(st.floats(-7.0, 7.0), st.floats(-7.0, 7.0), st.floats(-1e200, 1e200), st.one_of(WILD, st.floats())),
)
# macro steps: the paper's and others; long ones too, where each stage's last bit still reaches the state
STEP_H = mostly(st.one_of(st.sampled_from([1e-4, 1e-4, 5e-5, 1e-3]), st.floats(1e-6, 1e-2), st.floats(1e-2, 1.0)),
                st.sampled_from([0.0, -0.0, -1e-4, 10.0, 1e300]))
PLANT_INPUTS = st.tuples(STEP_H, *(mostly(st.floats(-300.0, 300.0), st.one_of(WILD, st.floats())) for _ in range(4)))
PLANT_T0 = st.one_of(st.integers(0, 100_000).map(lambda k: k * 1e-4), st.floats(-10.0, 100.0),
                     st.sampled_from([-1e4, -1419.0, 1e300, -0.0]))


# --- plant ---------------------------------------------------------------------------------------------------------

@settings(SETTINGS, max_examples=300)
@given(values=PLANT_VALUES, state=PLANT_STATES, inputs=st.lists(PLANT_INPUTS, min_size=1, max_size=8), t0=PLANT_T0)
def test_plant_steps_bit_for_bit(lib, values, state, inputs, t0):
    py, c = outcome(make_plant, values), outcome(NativePlant, lib, values)
    same(py, c, "make_plant")
    if py[0] == "fault":
        assert py[1] == "parameter"
        return
    py, c = py[1], c[1]
    assert exact(py.constants) == exact(c.constants)
    if state is not None:
        py.set_state(*state)
        c.set_state(*state)
    mass = outcome(py.mass, t0)
    same(mass, outcome(c.mass, t0))
    if mass[0] == "ok":
        same(outcome(py.outputs, t0), outcome(c.outputs, t0))
    t = t0
    for h, tau1, tau2, fx, fy in inputs:
        same(outcome(py.step, t, h, tau1, tau2, fx, fy), outcome(c.step, t, h, tau1, tau2, fx, fy), "plant step")
        # the state the step leaves (unchanged after PlantDiverged), what it keeps of the pose, F_load
        assert bits(py.state + py.position() + py.velocity() + py.exerted) == \
            bits(c.state + c.position() + c.velocity() + c.exerted)
        t = t + h


def test_plant_paper_scenario_steps_bit_for_bit(lib):
    """The paper's plant, 2000 steps of h = 1e-4 s with varying inputs, then a reset: equal bits throughout."""
    py, c = make_plant(), NativePlant(lib)
    t = 0.0
    for k in range(2000):
        inputs = (20.0 * math.sin(k * 1e-2), -15.0 * math.cos(k * 3e-3), 40.0 - 0.01 * k, -30.0 + 0.02 * k)
        assert bits(py.step(t, 1e-4, *inputs)) == bits(c.step(t, 1e-4, *inputs))
        t += 1e-4
    py.reset()
    c.reset()
    assert bits(py.outputs(0.0)) == bits(c.outputs(0.0))


def paper_spread(rng, table, names, spread=0.5):
    """Values of ``names`` within +-``spread`` of the table's defaults, drawn by ``rng`` (no round numbers)."""
    return {name: table[name][0] * rng.uniform(1.0 - spread, 1.0 + spread) for name in names}


def test_plant_seeded_sweep_bit_for_bit(lib):
    """400 seeded draws of parameters (+-50 %), state, step h (1e-5 .. 1 s) and inputs, five steps each.

    Hypothesis favours round values (0.0 forces, the paper's state), for which different rounding can coincide;
    these draws have none, and long steps let each RK4 stage's last bit reach the state."""
    rng = random.Random(30)
    for _ in range(400):
        values = paper_spread(rng, PLANT_PARAMETERS, ARM + ("m_final", "m_delta", "m_tau"))
        values.update(q1_0=rng.uniform(-3.0, 3.0), q2_0=rng.uniform(-3.0, 3.0), substeps=rng.choice([1, 1, 2, 3]))
        values.update(paper_spread(rng, PLANT_PARAMETERS, ("m_a", "m_b", "m_period")), m_law=rng.choice([0, 1, 2]),
                      m_start=rng.uniform(-1.0, 1.0), m_points=rng.randint(1, MAX_MASS_POINTS))
        values.update(table(rng.uniform(0.0, 1.0), [rng.uniform(1e-3, 2.0) for _ in POINTS[1:]],
                            [rng.uniform(5.0, 60.0) for _ in POINTS]))
        py, c = make_plant(values), NativePlant(lib, values)
        state = (values["q1_0"], values["q2_0"], rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0))
        py.set_state(*state)
        c.set_state(*state)
        t = rng.uniform(0.0, 10.0)
        for _ in range(5):
            h = 10.0 ** rng.uniform(-5.0, 0.0)
            inputs = [rng.uniform(-300.0, 300.0) for _ in range(4)]
            same(outcome(py.step, t, h, *inputs), outcome(c.step, t, h, *inputs))
            t = t + h


@pytest.mark.parametrize("law", [
    {"m_law": 1, "m_a": 47.3, "m_b": 11.9, "m_period": 0.02, "m_start": 0.00731},
    {"m_law": 1, "m_a": 5.0, "m_b": 45.0, "m_period": 2e-4, "m_start": -0.3},
    {"m_law": 2, "m_points": 5, **table(0.013, [0.21, 1e-4, 0.7, 2.1, 1.0, 1.0, 1.0], [50.0, 12.5, 40.0, 7.0, 33.3,
                                                                                       1.0, 1.0, 1.0])},
    {"m_law": 2, "m_points": 1, "m_t0": 0.5, "m_m0": 21.0},
], ids=["square", "square-fast", "table", "table-one-point"])
def test_plant_mass_laws_bit_for_bit(lib, law):
    """Each law's m(t) on a fine grid through its switches and breakpoints (and the ends, -0.0, NaN), and a run of
    paper steps across them: equal bits."""
    py, c = make_plant(law), NativePlant(lib, law)
    times = [k * 1.7e-5 for k in range(-100, 60_000, 7)] + [-0.0, 1e300, NAN, 0.00731, 0.013, 0.223, 0.2231]
    assert bits([py.mass(t) for t in times]) == bits([c.mass(t) for t in times])
    assert len({py.mass(t) for t in times}) >= min(2, law.get("m_points", 2))  # the law varies over the grid
    t = 0.0
    for k in range(600):
        inputs = (5.0 * math.sin(k * 1e-2), -3.0, 10.0 - 0.01 * k, 4.0)
        assert bits(py.step(t, 5e-4, *inputs)) == bits(c.step(t, 5e-4, *inputs))
        t += 5e-4


@pytest.mark.parametrize("values", [
    {"m_law": 3}, {"m_law": -1}, {"m_a": 0.0}, {"m_b": -1.0}, {"m_period": 0.0}, {"m_start": INF},
    {"m_points": 0}, {"m_points": 9}, {"m_t3": -1.0}, {"m_m6": 0.0}, {"m_points": 3, "m_t2": 1.0},
    {"m_points": 4, "m_t2": 0.5, "m_law": 2}, {"m_points": 2, "m_t2": 0.5},
])
def test_plant_mass_law_refusals_are_python_s(lib, values):
    """A bad mass-law parameter: the same ParameterError message from C as from make_plant (a decreasing time past
    the m_points used is no error)."""
    py, c = outcome(make_plant, values), outcome(NativePlant, lib, values)
    same(py, c)
    assert py[0] == ("ok" if values == {"m_points": 2, "m_t2": 0.5} else "fault"), py


def test_plant_faults_of_python_arithmetic(lib):
    """Where Python's math raises inside the step: exp overflow, sin of an infinity, x / 0.0, a non-finite state."""
    cases = [  # (t, state, h, inputs)
        (-1e4, None, 1e-4, (0.0, 0.0, 0.0, 0.0)),  # exp(5000): OverflowError
        (0.0, (0.5, 2.0, 1e200, 0.0), 1e-4, (0.0, 0.0, 0.0, 0.0)),  # an infinite angle: ValueError
        (0.0, None, 0.0, (0.0, 0.0, 0.0, 0.0)),  # h = 0: ZeroDivisionError after the pose is stored
        (0.0, None, 1e-4, (NAN, 0.0, 0.0, 0.0)),  # a NaN state: _check_finite
    ]
    seen = set()
    for t, state, h, inputs in cases:
        py, c = make_plant(), NativePlant(lib)
        if state is not None:
            py.set_state(*state)
            c.set_state(*state)
        a, b = outcome(py.step, t, h, *inputs), outcome(c.step, t, h, *inputs)
        same(a, b)
        assert a[0] == "fault"
        seen.add(a[2].split("(")[-1])
        assert bits(py.state + py.position()) == bits(c.state + c.position())
    assert seen == {"math range error)", "math domain error)", "float division by zero",
                    "plant state is not finite after the step at t = 0.0 s"}


# --- human ---------------------------------------------------------------------------------------------------------

HUMAN_VALUES = spoilt(
    st.fixed_dictionaries({
        "K": around(500.0), "T_z": st.one_of(around(1.0), st.just(0.0)), "T_p": around(0.1),
        "F_max": around(100.0), "dx_d": st.floats(-0.5, 0.5), "dy_d": st.floats(-0.5, 0.5),
        "t_move": st.one_of(around(0.6), st.just(0.0), st.floats(1e-4, 1e-2)),
    }),
    bad_real(tuple(HUMAN_PARAMETERS)))
HUMAN_H = mostly(st.one_of(st.sampled_from([1e-4, 1e-4, 1e-3, 0.05]), st.floats(1e-6, 1.0)),
                st.sampled_from([0.0, -1e-4, NAN, INF]))
HUMAN_INPUT = st.one_of(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
                        st.tuples(st.one_of(WILD, st.floats()), st.floats(-1.0, 1.0)))
HUMAN_CALL = st.one_of(HUMAN_INPUT, HUMAN_INPUT, HUMAN_INPUT, st.tuples(HUMAN_VALUES, HUMAN_H))


def make_human_retuned(core, values, h):
    """fmus/comanip_human.py's rebuild on a retune or another step: a fresh core keeping zx, zy, origin."""
    fresh = make_human(values, h=h, t_start=core.t_start)
    fresh.zx, fresh.zy, fresh.origin = core.zx, core.zy, core.origin
    return fresh


@SETTINGS
@given(values=HUMAN_VALUES, h=HUMAN_H, t_start=st.one_of(st.just(0.0), st.floats(-5.0, 5.0)),
       t_offset=st.one_of(st.just(0.0), st.floats(-1.0, 1.0)), calls=st.lists(HUMAN_CALL, min_size=1, max_size=40))
def test_human_steps_bit_for_bit(lib, values, h, t_start, t_offset, calls):
    py, c = outcome(make_human, values, h, t_start), outcome(NativeHuman, lib, values, h, t_start)
    same(py, c, "make_human")
    if py[0] == "fault":
        assert py[1] == "parameter"
        return
    py, c = py[1], c[1]
    t = t_start + t_offset
    for call in calls:
        if isinstance(call[0], dict):  # a retune (new values) or another step size
            fresh = outcome(make_human_retuned, py, *call)
            same(fresh, outcome(c.retune, *call), "human retune")
            if fresh[0] == "ok":
                py = fresh[1]
        else:
            assert bits(py.step(t, *call)) == bits(c.step(t, *call))
            t = t + py.h
        assert bits((py.zx, py.zy, py.h) + (py.origin or ())) == bits((c.zx, c.zy, c.h) + (c.origin or ()))
        assert exact(py.constants) == exact(c.constants)
        assert (py.origin is None) == (c.origin is None)


def test_human_seeded_sweep_bit_for_bit(lib):
    """200 seeded draws of parameters (+-50 %), h, t_start and 30 samples each, with a retune or another h at times."""
    rng = random.Random(31)
    for _ in range(200):
        values = paper_spread(rng, HUMAN_PARAMETERS, tuple(HUMAN_PARAMETERS))
        h, t_start = 10.0 ** rng.uniform(-5.0, -1.0), rng.uniform(-1.0, 1.0)
        py, c = make_human(values, h, t_start), NativeHuman(lib, values, h, t_start)
        t = t_start + rng.choice([0.0, rng.uniform(-0.1, 0.1)])
        for _ in range(30):
            if rng.random() < 0.1:
                values = {**values, **paper_spread(rng, HUMAN_PARAMETERS, ("dx_d", "dy_d", "F_max"))}
                h = rng.choice([h, 10.0 ** rng.uniform(-5.0, -1.0)])
                py = make_human_retuned(py, values, h)
                c.retune(values, h)
            x, y = rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)
            assert bits(py.step(t, x, y)) == bits(c.step(t, x, y))
            t = t + h
        assert bits((py.zx, py.zy) + py.origin) == bits((c.zx, c.zy) + c.origin)


@SETTINGS
@given(t=st.one_of(st.floats(-1.0, 2.0), st.floats()), t_move=st.one_of(st.floats(0.0, 2.0), st.floats()))
def test_minimum_jerk_bit_for_bit(lib, t, t_move):
    from comanip.plant.human import minimum_jerk

    assert bits([minimum_jerk(t, t_move)]) == bits([lib.cm_minimum_jerk(t, t_move)])


# --- controller ----------------------------------------------------------------------------------------------------

@st.composite
def controller_values(draw):
    """Controller parameter values around the paper's: p 1..5, mode 0/1, delay_steps 0..4, T and T0 on the grid,
    first_sample skip/stale."""
    v = {name: draw(around(CONTROLLER_PARAMETERS[name][0])) for name in ARM}
    p = draw(st.integers(1, 5))
    v["p"] = p
    M_min = draw(around(10.0))
    gains = [draw(around(1e5))] + [draw(st.floats(0.0, 1e3)) for _ in range(p - 1)]
    gains.append(M_min * draw(st.one_of(st.floats(-0.75, -0.25), st.floats(-0.99, 2.0))))  # M_min + K_p > 0
    for i in range(6):  # K above K_p: ignored, but set
        v[f"K_{i}"] = gains[i] if i <= p else draw(st.floats(-1e6, 1e6))
    h = draw(st.one_of(st.sampled_from([1e-4, 1e-4, 5e-5, 2e-4, 1e-3]), st.floats(1e-5, 1e-3)))
    n_T0 = draw(st.integers(1, 25))
    n_T = n_T0 + draw(st.integers(1, 25))
    v.update(h=h, T=n_T * h, T0=n_T0 * h, Phi=draw(st.floats(0.0, 6.0)), M_min=M_min,
             mode=draw(st.sampled_from([0, 1, 1])), delay_steps=draw(st.integers(0, min(4, n_T0 - 1))),
             F_H_max=draw(around(100.0)), first_sample=draw(st.sampled_from([0, 1])))
    v["M_max"] = v["M_min"] + draw(st.floats(0.0, 60.0))
    return v


BAD_CONTROLLER = st.one_of(
    bad_real(ARM + ("T", "T0", "Phi", "M_min", "M_max", "h", "F_H_max", "K_0", "K_1", "K_2")),
    st.tuples(st.just("p"), st.sampled_from([0, -1, 6])),
    st.tuples(st.just("mode"), st.sampled_from([-1, 2, 7])),
    st.tuples(st.just("first_sample"), st.sampled_from([-1, 2, 5])),
    st.tuples(st.just("delay_steps"), st.sampled_from([-1, 5, 3, 4])),  # 3, 4: maybe >= T0 / h
    st.tuples(st.just("T0"), st.sampled_from([0.01, 0.02, 0.0051234])),  # >= T, off the grid
    st.tuples(st.just("T"), st.sampled_from([0.0100000001, 0.0123456, 1e300])),
    st.tuples(st.just("K_1"), st.sampled_from([-10.0, -1e3, -50.0])),  # K_p <= -M_min (p = 1), K_1 < 0 (p > 1)
    st.tuples(st.just("K_0"), st.sampled_from([0.0, -0.0, -1.0])),
    st.tuples(st.just("M_max"), st.floats(0.0, 9.0)),
)
CONTROLLER_VALUES = spoilt(controller_values(), BAD_CONTROLLER)
PAPER_Q = (math.pi / 6.0, 2.0 * math.pi / 3.0)


@st.composite
def controller_inputs(draw):
    """A sequence of samples (q1, q2, dq1, dq2): a smooth random walk, with an odd singular, wild or jumping one."""
    scale = draw(st.sampled_from([1e-6, 1e-4, 1e-3, 1e-2, 1.0]))
    q1, q2 = draw(st.floats(-0.5, 0.5)) + PAPER_Q[0], draw(st.floats(-0.5, 0.5)) + PAPER_Q[1]
    dq1, dq2 = draw(st.floats(-0.1, 0.1)), draw(st.floats(-0.1, 0.1))
    samples = []
    for _ in range(draw(st.integers(1, 70))):
        kind = draw(st.sampled_from(["walk"] * 12 + ["singular", "wild", "jump"]))
        if kind == "singular":  # theta2 = theta1 (+ a little): sd within the tolerance, or just outside
            samples.append((q1, q1 + draw(st.sampled_from([0.0, 1e-7, -3e-7, 2e-6, math.pi])), dq1, dq2))
            continue
        if kind == "wild":
            sample = [q1, q2, dq1, dq2]
            sample[draw(st.integers(0, 3))] = draw(st.one_of(WILD, st.floats()))
            samples.append(tuple(sample))
            continue
        step = 100.0 if kind == "jump" else 1.0
        dq1 += step * draw(st.floats(-scale, scale))
        dq2 += step * draw(st.floats(-scale, scale))
        q1 += 1e-4 * dq1
        q2 += 1e-4 * dq2
        samples.append((q1, q2, dq1, dq2))
    return samples


def controller_state(core):
    """What a step leaves in a controller, Python's or C's: the chains, the previous q', the holds, the forces sent."""
    if isinstance(core, EstimateScaleController):
        eta, prev, hold = (core.est_x.eta, core.est_y.eta), core.prev_dq, (core.hold_x, core.hold_y)
        sent = (core.sent_x, core.sent_y)
    else:
        eta, prev, hold, sent = core.eta, core.prev_dq, core.hold, core.sent
    return (len(eta[0]), bits(eta[0] + eta[1]), prev is None, bits(prev or ()), bits(hold), len(sent[0]),
            bits(sent[0] + sent[1]), exact(core.constants))


@SETTINGS
@given(values=CONTROLLER_VALUES, samples=controller_inputs(), t_start=st.one_of(st.just(0.0), st.floats(-2.0, 2.0)),
       first=st.one_of(st.just(0), st.integers(-60, 60)), retune=st.one_of(st.none(), st.tuples(
           st.integers(0, 69), st.one_of(st.floats(0.0, 6.0).map(lambda phi: {"Phi": phi}), CONTROLLER_VALUES))))
def test_controller_steps_bit_for_bit(lib, values, samples, t_start, first, retune):
    py = outcome(lambda: EstimateScaleController(controller_params(values), t_start=t_start))
    c = outcome(NativeController, lib, values, t_start)
    same(py, c, "controller_params")
    if py[0] == "fault":
        assert py[1] == "parameter"
        return
    py, c = py[1], c[1]
    h = py.params.h
    t = t_start + first * h  # the first sample: on the grid, possibly before t_start (a negative step number)
    for k, sample in enumerate(samples):
        if retune is not None and retune[0] == k:  # the FMU's core.retune(controller_params(values)) (Phi: tunable)
            changed = {**values, **retune[1]} if len(retune[1]) == 1 else retune[1]
            same(outcome(lambda v: py.retune(controller_params(v)), changed), outcome(c.retune, changed),
                 "controller retune")
        step = outcome(py.step, t, *sample)
        same(step, outcome(c.step, t, *sample), "controller step")
        if step[0] == "ok":
            event(f"controller phase {step[1][6]}")
        assert controller_state(py) == controller_state(c)
        t = t + h


def test_controller_seeded_sweep_bit_for_bit(lib):
    """200 seeded draws: the arm, M_min, Phi, F_H_max within +-50 %, p 1..5 with gains K_0 ~ 1e5, h, T and T0 on
    its grid, mode, delay_steps, first_sample; 80 samples of a random walk each (two cycles or more), Phi retuned at
    times."""
    rng = random.Random(32)
    for _ in range(200):
        values = paper_spread(rng, CONTROLLER_PARAMETERS, ARM + ("M_min", "Phi", "F_H_max"))
        p = rng.randint(1, 5)
        gains = [1e5 * rng.uniform(0.5, 1.5)] + [rng.uniform(0.0, 50.0) for _ in range(p - 1)]
        gains.append(values["M_min"] * rng.uniform(-0.75, 0.5))
        h, n_T0 = rng.choice([1e-4, 5e-5, 2e-4, 10.0 ** rng.uniform(-5.0, -3.0)]), rng.randint(1, 30)
        values.update({f"K_{i}": gains[i] for i in range(p + 1)}, p=p, h=h, T0=n_T0 * h,
                      T=(n_T0 + rng.randint(1, 30)) * h, M_max=values["M_min"] * rng.uniform(1.0, 6.0),
                      mode=rng.choice([0, 1, 1, 1]), delay_steps=rng.randint(0, min(4, n_T0 - 1)),
                      first_sample=rng.choice([0, 1]))
        t_start = rng.uniform(-1.0, 1.0)
        py = EstimateScaleController(controller_params(values), t_start=t_start)
        c = NativeController(lib, values, t_start)
        q = [PAPER_Q[0] + rng.uniform(-0.3, 0.3), PAPER_Q[1] + rng.uniform(-0.3, 0.3), rng.uniform(-0.1, 0.1),
             rng.uniform(-0.1, 0.1)]
        scale = 10.0 ** rng.uniform(-6.0, -3.0)
        t = t_start + rng.randint(-3, 3) * h
        for _ in range(80):
            if rng.random() < 0.05:
                values = {**values, "Phi": rng.uniform(0.0, 6.0)}
                py.retune(controller_params(values))
                c.retune(values)
            q[2] += rng.uniform(-scale, scale)
            q[3] += rng.uniform(-scale, scale)
            q[0] += h * q[2]
            q[1] += h * q[3]
            step = outcome(py.step, t, *q)
            same(step, outcome(c.step, t, *q))
            assert controller_state(py) == controller_state(c)
            if step[0] == "fault":
                break
            t = t + h


def test_controller_retune_keeps_what_python_keeps(lib):
    """retune binds the new parameters' constants but keeps the estimators' gains, their h and the predictor's
    length from construction, in Python and in C: after retunes that change all of them, equal steps."""
    first = {"p": 2, "K_0": 1.1e5, "K_1": 3.0, "K_2": -4.0, "delay_steps": 0, "T": 0.002, "T0": 0.001}
    for later in ({"p": 3, "K_0": 9e4, "K_1": 2.0, "K_2": 1.0, "K_3": -2.0, "h": 2e-4, "delay_steps": 2, "Phi": 2.5},
                  {**first, "delay_steps": 2, "h": 5e-5, "Phi": 0.5}, {**first, "mode": 0}):
        for start in (first, {**first, "delay_steps": 3}):
            py, c = EstimateScaleController(controller_params(start)), NativeController(lib, start)
            t, q = 0.0, [0.5, 2.0, 0.01, -0.02]
            for k in range(60):
                if k == 7:
                    py.retune(controller_params(later))
                    c.retune(later)
                q[2] += 1e-5 * math.sin(k)
                q[3] += 1e-5 * math.cos(k)
                same(outcome(py.step, t, *q), outcome(c.step, t, *q))
                assert controller_state(py) == controller_state(c)
                t += 1e-4


def test_controller_paper_scenario_both_modes_bit_for_bit(lib):
    """The paper's closed loop in Python (plant, human, controller; 0.3 s) with the C controller fed the same
    samples: equal outputs at every step, in both modes and with delay_steps 0 and 1."""
    for values in ({"mode": 1, "delay_steps": 0}, {"mode": 1, "delay_steps": 1}, {"mode": 0}):
        py, c = EstimateScaleController(controller_params(values)), NativeController(lib, values)
        plant, human = make_plant(), make_human()
        t, phases = 0.0, set()
        for _ in range(3000):
            force = human.step(t, *plant.position())
            sample = plant.state
            a, b = py.step(t, *sample), c.step(t, *sample)
            assert bits(a) == bits(b)
            phases.add(b[6])
            plant.step(t, 1e-4, a[0], a[1], force[0], force[1])
            t += 1e-4
        assert phases == ({0.0} if values["mode"] == 0 else {0.0, 1.0})


def test_controller_faults_and_their_messages(lib):
    """A non-finite input, a singular J, an estimate and a torque beyond their bounds, round() of an infinity."""
    cases = [  # (values, t, samples): the last sample fails
        ({}, 0.0, [(0.5, NAN, 0.0, 0.0)]),
        ({}, 0.0, [(0.5, 0.5 + 1e-7, 0.0, 0.0)]),
        ({"delay_steps": 0}, 0.0, [(0.5, 2.0, 0.0, 0.0), (0.5, 2.0, 1.0, 0.0)]),  # q'' = 1e4 rad/s^2: F_hat = 5e4 N
        ({"mode": 0}, 0.0, [(0.5, 2.0, 0.0, 0.0), (0.5, 2.0, 10.0, 0.0)]),  # tau_lin beyond the bound
        ({}, 1e308, [(0.5, 2.0, 0.0, 0.0)]),  # (t - t_start) / h = inf: Python's round() raises OverflowError
    ]
    faults = []
    for values, t, samples in cases:
        py, c = EstimateScaleController(controller_params(values)), NativeController(lib, values)
        for sample in samples:
            a, b = outcome(py.step, t, *sample), outcome(c.step, t, *sample)
            same(a, b)
            t += 1e-4
        assert a[0] == "fault"
        faults.append((a[1], a[2].split(" ")[0]))
    assert faults == [("input", "non-finite"), ("diverged", "Jacobian"), ("diverged", "estimate"),
                      ("diverged", "torque"), ("failed", "cannot")]


# --- numbers in messages: Python's repr and format ----------------------------------------------------------------

EDGES = [0.0, -0.0, INF, -INF, NAN, -NAN, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 1e16,
         1e15, 9999999999999998.0, 1e16 - 2.0, 123456789012345680.0, 0.0001, 0.00001, 0.000123, 1e-5, 1e22, 1e23,
         2.0**53, 2.0**63, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 100.0, 1.5, -2.5, 1e-7, 1e100, 1e-100, 4.35, 0.5, 1e21, 1e-4,
         999999.5, 9.5e-5, 0.1 + 0.2, 1e305, 1.1e-320]


def powers_of_two():
    """2^k for every exponent of a double and each one's neighbours (below a power of 2 the gap halves)."""
    for k in range(-1074, 1024):
        x = math.ldexp(1.0, k)
        yield from (x, math.nextafter(x, 0.0), math.nextafter(x, INF))


def test_repr_edges_and_powers_of_two(lib):
    for x in [*EDGES, *powers_of_two()]:
        assert repr_c(lib, x) == repr(x), x
        assert repr_c(lib, -x) == repr(-x), -x
    for n in (0, -3, 7, 2**31 - 1, -(2**31), 2**63 - 1, -(2**63)):
        assert repr_int_c(lib, n) == repr(n)


DOUBLES = st.one_of(st.floats(), st.integers(0, 2**64 - 1).map(lambda n: struct.unpack("<d", struct.pack("<Q", n))[0]))


@settings(max_examples=3000, deadline=None)
@given(x=DOUBLES)
def test_repr_and_format_of_random_doubles(lib, x):
    assert repr_c(lib, x) == repr(x)
    assert format_g_c(lib, x, 6) == format(x, ".6g") == format(x, "g")
    assert format_g_c(lib, x, 3) == format(x, ".3g")


@settings(max_examples=1000, deadline=None)
@given(x=st.one_of(st.floats(-1e18, 1e18), st.integers(-2**52, 2**52).map(lambda k: k + 0.5),
                   st.floats(allow_nan=False, allow_infinity=False)))
def test_round_half_even(lib, x):
    assert lib.cm_round_half_even(x) == round(x)  # Python's int and C's double compared exactly (-0.0 is 0)


@settings(max_examples=500, deadline=None)
@given(h=st.one_of(st.sampled_from([1e-4, 5e-5, 1e-3]), st.floats(1e-300, 1e3)),
       value=st.one_of(st.integers(-3, 10**6).map(float), st.floats(-1.0, 1e3), st.floats(0.0, 1e308), WILD),
       on_grid=st.booleans(), off=st.one_of(st.just(0.0), st.floats(-3e-9, 3e-9)))
def test_require_multiple_of_step(lib, h, value, on_grid, off):
    """Whole multiples of h, off the grid, and just about on it (the relative 1e-9 of the rule, either side)."""
    if on_grid and math.isfinite(value):
        value = value * h * (1.0 + off)
    same(outcome(require_multiple_of_step, "T", value, h), outcome(require_multiple_of_step_c, lib, "T", value, h))


@pytest.mark.parametrize("p, D", [(1, 0), (1, 2), (3, 0)])
def test_controller_first_sample_conventions_bit_for_bit(lib, p, D):
    """first_sample skip and stale, Python and C, on the same 250 samples: equal bits in each convention.  The two
    conventions differ at a window's samples 0 .. D^; for D^ = 0 only there (the chain, fed the same samples, stays
    the same; for D^ > 0 the predictor passes the difference on)."""
    values = {"p": p, "K_0": 1e5, "K_1": -5.0 if p == 1 else 40.0, "K_2": 2.0, "K_3": -4.0, "delay_steps": D}
    rng = random.Random(33)
    q = [PAPER_Q[0], PAPER_Q[1], 0.0, 0.0]
    samples = []
    for _ in range(250):
        q[2] += rng.uniform(-1e-5, 1e-5)
        q[3] += rng.uniform(-1e-5, 1e-5)
        q[0] += 1e-4 * q[2]
        q[1] += 1e-4 * q[3]
        samples.append(tuple(q))
    runs = {}
    for convention in (0, 1):
        v = {**values, "first_sample": convention}
        py, c = make_controller_pair(lib, v)
        rows = [py.step(k * 1e-4, *s) for k, s in enumerate(samples)]
        assert bits(sum(rows, ())) == bits(sum((c.step(k * 1e-4, *s) for k, s in enumerate(samples)), ()))
        runs[convention] = rows
    n_T = 100
    for k, (skip, stale) in enumerate(zip(runs[0], runs[1])):
        first = k % n_T <= D
        if first:
            assert skip[4:6] != stale[4:6], k  # F_R
        elif D == 0:
            assert skip == stale, k


def make_controller_pair(lib, values):
    return EstimateScaleController(controller_params(values)), NativeController(lib, values)
