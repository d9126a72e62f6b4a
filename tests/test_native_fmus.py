"""The native twins of the FMUs (docs/native-twins.md) beside their pythonfmu twins, through fmpy, FMI 2.0 and 3.0.

Each native FMU and the pythonfmu FMU of the same model get the same calls: the same seeded random inputs, with
parameters set away from their defaults, communication steps of several fixed steps and slivers, retunes of the
tunable parameters mid-run, FMU states taken and restored, several instances at once; every output of every step
must have the same bits, every call the same status and the same log (errors and warnings, as text and category).
Then a list of bad calls, each refused by both with the same status and message.  Where the native FMU answers
differently, on purpose, the test says so and asserts the native answer (docs/native-twins.md, "The FMI layer").
"""

import ctypes
import math
import re

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from tests.native_fmus import built_native_fmus

MODELS = ("ComanipPlant", "ComanipHuman", "ComanipController")
H = 1e-4
OK, WARNING, ERROR = 0, 1, 3

# parameters set away from their defaults (valid ones: the run must go on)
PARAMETERS = {
    "ComanipPlant": {"l1": 0.65, "m2": 2.5, "m_final": 12.0, "m_delta": 25.0, "m_tau": 2.5, "substeps": 2},
    "ComanipHuman": {"K": 450.0, "T_p": 0.12, "F_max": 80.0, "dx_d": 0.25, "dy_d": -0.1, "t_move": 0.05},
    "ComanipController": {"Phi": 2.5, "F_H_max": 120.0, "delay_steps": 0, "M_max": 45.0, "T": 0.012,
                          "first_sample": 0},
}
# tunable parameters retuned mid-run: name -> values taken in turn
RETUNES = {"ComanipHuman": {"dx_d": (0.3, 0.1), "F_max": (60.0, 90.0)}, "ComanipController": {"Phi": (2.0, 3.5)}}


@pytest.fixture(scope="session")
def twins(tmp_path_factory):
    """{fmi: {model: (pythonfmu FMU, native FMU)}} for FMI 2.0 and 3.0 (the native ones built for this machine)."""
    from comanip.orchestrator.fmu_build import fmu_paths

    out = {}
    for fmi in (2, 3):
        native = built_native_fmus(tmp_path_factory.mktemp(f"native{fmi}"), fmi=fmi)
        python = fmu_paths(fmi=fmi)
        out[fmi] = {name: (python[name], native[name]) for name in MODELS}
    return out


@pytest.fixture(scope="session")
def unzipped(twins):
    """{path: its extraction folder}, extracted once."""
    return {path: extract(str(path)) for pair in (p for m in twins.values() for p in m.values()) for path in pair}


class Host:
    """One FMU instance driven through fmpy's FMU2Slave / FMU3Slave, variables by name, every call's status and
    the messages it logged kept."""

    def __init__(self, path, unzipdir, fmi, name="twin", guid=None, instantiate=True):
        self.fmi = fmi
        self.md = read_model_description(str(path))
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages = []  # (status, text, category)
        kind = __import__("fmpy.fmi2" if fmi == 2 else "fmpy.fmi3", fromlist=["x"])
        cls = kind.FMU2Slave if fmi == 2 else kind.FMU3Slave
        self.fmu = cls(guid=guid or self.md.guid, unzipDirectory=unzipdir,
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        if fmi == 2:
            from comanip.orchestrator.cosim.master import fmi2_callbacks

            self._log = []
            self.callbacks = fmi2_callbacks(name, self._log)
        if instantiate:
            self.instantiate()

    def instantiate(self):
        if self.fmi == 2:
            self.fmu.instantiate(callbacks=self.callbacks)
        else:
            def on_message(env, status, category, message):
                self.messages.append((status, message.decode("utf-8", "replace") if message else "",
                                      category.decode("utf-8", "replace") if category else ""))

            self.fmu.instantiate(logMessage=on_message)

    def log(self):
        """The messages so far: (status, text, category)."""
        if self.fmi == 2:
            self.messages.extend((m.status, m.text, m.category) for m in self._log)
            del self._log[:]
        return self.messages

    def vr(self, name):
        return name if isinstance(name, int) else self.var[name].valueReference

    def call(self, what, *args):
        """(status, result, messages logged during the call) of one call; fmpy's exception is the status."""
        before = len(self.log())
        try:
            result, status = self._call(what, *args), OK
        except FMICallException as exc:
            result, status = None, exc.status
        return status, result, self.log()[before:]

    def _call(self, what, *args):
        f, fmi = self.fmu, self.fmi
        if what == "init":
            start = args[0] if args else 0.0
            if fmi == 2:
                f.setupExperiment(startTime=start)
                f.enterInitializationMode()
            else:
                f.enterInitializationMode(startTime=start)
            return None
        if what == "setupExperiment":
            start, stop = (args + (0.0, None))[:2] if args else (0.0, None)
            return f.setupExperiment(startTime=start, stopTime=stop)
        if what == "enterInitializationMode" and fmi == 3:
            return f.enterInitializationMode(startTime=args[0] if args else 0.0)
        if what == "doStep":
            return f.doStep(currentCommunicationPoint=args[0], communicationStepSize=args[1])
        if what in ("get", "set"):
            names = args[0] if isinstance(args[0], tuple) else (args[0],)
            kind = args[2] if len(args) > 2 else None
            if kind is None:
                first = names[0]
                integer = not isinstance(first, int) and self.var[first].type in ("Integer", "Int32")
                kind = "Integer" if integer else "Real"
            method = {("get", "Real"): "getReal", ("get", "Integer"): "getInteger", ("set", "Real"): "setReal",
                      ("set", "Integer"): "setInteger", ("get", "Boolean"): "getBoolean",
                      ("set", "Boolean"): "setBoolean", ("get", "String"): "getString",
                      ("set", "String"): "setString"}[what, kind]
            if fmi == 3:
                method = method.replace("Real", "Float64").replace("Integer", "Int32")
            vrs = [self.vr(n) for n in names]
            if what == "get":
                return getattr(f, method)(vrs)
            values = args[1] if isinstance(args[1], tuple) else (args[1],)
            return getattr(f, method)(vrs, list(values))
        return getattr(f, what)(*args)

    def set_values(self, values):
        for name, value in values.items():
            status, _, log = self.call("set", name, value)
            assert status == OK, log

    def free(self):
        self.fmu.freeInstance()


def _pair(twins, unzipped, fmi, model, name="twin"):
    python, native = twins[fmi][model]
    return Host(python, unzipped[python], fmi, name), Host(native, unzipped[native], fmi, name)


def _same_bits(a, b):
    """Equal as doubles bit for bit (every NaN the same NaN)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(np.isnan(a), np.isnan(b)) and \
        np.array_equal(np.where(np.isnan(a), 0.0, a).view(np.uint64), np.where(np.isnan(b), 0.0, b).view(np.uint64))


def _io(host):
    md = host.md
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    return inputs, outputs


def _inputs(model, rng, n):
    """Seeded random input sequences near the paper scenario's values: {name: array of n}."""
    walk = lambda scale: scale * np.cumsum(rng.standard_normal(n))  # noqa: E731
    if model == "ComanipController":
        return {"q1": math.pi / 6 + walk(2e-5), "q2": 2 * math.pi / 3 + walk(2e-5), "dq1": walk(1e-4),
                "dq2": walk(1e-4)}
    if model == "ComanipPlant":
        return {"tau1": 2.0 * rng.standard_normal(n), "tau2": 2.0 * rng.standard_normal(n),
                "F_H_x": 5.0 * rng.standard_normal(n), "F_H_y": 5.0 * rng.standard_normal(n)}
    return {"x": -0.0 + walk(1e-4), "y": 0.52 + walk(1e-4)}


def _drive(hosts, model, seed, steps, fixed_step, start=0.0, parameters=None):
    """The same calls on every host: parameters (``parameters``, else PARAMETERS'), then ``steps`` communication
    steps from the same seeded inputs (fixed-step FMUs: mostly h, some of 2-4 h, slivers; variable-step: random
    steps), retunes mid-run.  Returns per host (outputs after each step, statuses, log)."""
    rng = np.random.default_rng(seed)
    inputs = _inputs(model, rng, steps)
    kinds = rng.integers(0, 10, steps)
    multiples = rng.integers(2, 5, steps)
    factors = rng.uniform(0.3, 3.0, steps)
    retunes = RETUNES.get(model, {})
    results = []
    for host in hosts:
        in_names, out_names = _io(host)
        assert set(in_names) == set(inputs)
        statuses = [host.call("init", start)[0]]
        host.set_values(PARAMETERS[model] if parameters is None else parameters)
        statuses.append(host.call("exitInitializationMode")[0])
        rows, t, k = [], start, 0
        for i in range(steps):
            statuses.append(host.call("set", tuple(in_names), tuple(float(inputs[n][i]) for n in in_names))[0])
            for j, (name, values) in enumerate(retunes.items()):
                if i == steps // 3 + 7 * j or i == 2 * steps // 3 + 7 * j:
                    statuses.append(host.call("set", name, values[i > steps // 2])[0])
            if fixed_step:
                n = int(multiples[i]) if kinds[i] == 0 else 1
                step = n * H
                if kinds[i] == 1:  # a host that adds up h: the step ends on the grid, a few ulps off n h
                    step = (start + (k + 1) * H) - t
                    n = 1
                statuses.append(host.call("doStep", t, step)[0])
                if kinds[i] == 2:  # and a sliver at the point it reached
                    statuses.append(host.call("doStep", t + step, 1e-12 * H)[0])
                k += n
                t = start + k * H
            else:
                step = float(factors[i]) * H
                statuses.append(host.call("doStep", t, step)[0])
                t += step
            read = out_names + ["time"] if host.fmi == 3 else out_names  # FMI 3.0: the independent variable too
            rows.append(host.call("get", tuple(read))[1])
        results.append((np.array(rows, dtype=np.float64), statuses, list(host.log())))
    return results


# ------------------------------------------------------------------ whole runs: equal bits


@pytest.mark.parametrize("fmi", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
@pytest.mark.parametrize("model", MODELS)
def test_random_inputs_give_the_same_outputs_bit_for_bit(twins, unzipped, fmi, model):
    python, native = _pair(twins, unzipped, fmi, model)
    try:
        (rows_p, status_p, log_p), (rows_n, status_n, log_n) = _drive(
            [python, native], model, seed=30 + fmi, steps=1500, fixed_step=model == "ComanipController")
    finally:
        python.free()
        native.free()
    assert status_n == status_p
    assert log_n == log_p
    assert not [m for m in log_p if m[0] == ERROR], log_p  # the run went on: every step computed
    assert _same_bits(rows_n, rows_p), np.nanmax(np.abs(rows_n - rows_p))
    if model == "ComanipController":  # the multi-step path ran, with its one-time warning
        assert [m[0] for m in log_n] == [WARNING], log_n
        assert log_n[0][1].endswith("a host stepping h (fmpy simulate: --output-interval 0.0001)"), log_n  # the fix


# the Plant's other mass laws (plant/parameters.py mass_law_of), switching and bending within the run's 0.15 s
MASS_LAWS = {
    "square": {"m_law": 1, "m_a": 45.0, "m_b": 12.0, "m_period": 0.02, "m_start": 0.013},
    "table": {"m_law": 2, "m_points": 4, "m_t0": 0.01, "m_m0": 50.0, "m_t1": 0.05, "m_m1": 9.0, "m_t2": 0.0501,
              "m_m2": 30.0, "m_t3": 0.12, "m_m3": 20.0},
}


@pytest.mark.parametrize("fmi", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
@pytest.mark.parametrize("law", MASS_LAWS)
def test_the_plant_s_mass_laws_give_the_same_outputs_bit_for_bit(twins, unzipped, fmi, law):
    python, native = _pair(twins, unzipped, fmi, "ComanipPlant")
    parameters = {**PARAMETERS["ComanipPlant"], **MASS_LAWS[law]}
    try:
        (rows_p, status_p, log_p), (rows_n, status_n, log_n) = _drive(
            [python, native], "ComanipPlant", seed=40 + fmi, steps=1500, fixed_step=False, parameters=parameters)
    finally:
        python.free()
        native.free()
    assert status_n == status_p and log_n == log_p
    assert not [m for m in log_p if m[0] == ERROR], log_p
    assert _same_bits(rows_n, rows_p), np.nanmax(np.abs(rows_n - rows_p))
    m_load = rows_p[:, _io(python)[1].index("m_load")]
    assert len(set(m_load)) >= (2 if law == "square" else 100), law  # the law switched / bent within the run


@pytest.mark.parametrize("fmi", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
@pytest.mark.parametrize("delay_steps", [0, 1])
def test_the_controller_s_stale_first_sample_gives_the_same_outputs_bit_for_bit(twins, unzipped, fmi, delay_steps):
    """Controller.first_sample = 1 (stale): -K_0 eta - K_1 x'' at a window's first samples, in both FMUs alike."""
    python, native = _pair(twins, unzipped, fmi, "ComanipController")
    parameters = {**PARAMETERS["ComanipController"], "first_sample": 1, "delay_steps": delay_steps}
    try:
        (rows_p, status_p, log_p), (rows_n, status_n, log_n) = _drive(
            [python, native], "ComanipController", seed=50 + fmi, steps=600, fixed_step=True, parameters=parameters)
    finally:
        python.free()
        native.free()
    assert status_n == status_p and log_n == log_p
    assert not [m for m in log_p if m[0] == ERROR], log_p
    assert _same_bits(rows_n, rows_p), np.nanmax(np.abs(rows_n - rows_p))


@pytest.mark.parametrize("fmi", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
@pytest.mark.parametrize("model", MODELS)
def test_a_run_that_fails_fails_the_same_way(twins, unzipped, fmi, model):
    """Inputs that drive the model out of its bounds: the same failing step, message, NaN outputs and refusals."""
    bad = {"ComanipController": ("dq1", 50.0), "ComanipPlant": ("tau1", 1e200), "ComanipHuman": ("x", math.nan)}
    name, value = bad[model]
    python, native = _pair(twins, unzipped, fmi, model)
    try:
        runs = []
        for host in (python, native):
            in_names, out_names = _io(host)
            calls = [host.call("init"), host.call("exitInitializationMode")]
            for k in range(6):
                calls.append(host.call("set", name, value if k == 3 else 0.0 if name != "x" else -0.0))
                calls.append(host.call("doStep", k * H, H))
            calls.append(host.call("get", tuple(out_names)))
            runs.append(calls)
    finally:
        python.free()
        native.free()
    for p, n in zip(*runs):
        assert n[0] == p[0] and n[2] == p[2], (p, n)
    assert _same_bits(runs[1][-1][1], runs[0][-1][1])
    assert all(math.isnan(v) for v in runs[1][-1][1])  # the failed state: NaN outputs
    assert any("failed earlier and cannot go on" in m[1] for c in runs[1] for m in c[2])


@pytest.mark.parametrize("fmi", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
def test_a_start_time_other_than_zero(twins, unzipped, fmi):
    model = "ComanipHuman"
    python, native = _pair(twins, unzipped, fmi, model)
    try:
        (rows_p, status_p, log_p), (rows_n, status_n, log_n) = _drive(
            [python, native], model, seed=7, steps=300, fixed_step=False, start=2.5)
    finally:
        python.free()
        native.free()
    assert status_n == status_p and log_n == log_p
    assert _same_bits(rows_n, rows_p)


# ------------------------------------------------------------------ FMU state, several instances


def test_a_failed_initialisation_is_over_once_a_state_before_it_is_set_and_initialisation_succeeds(twins, unzipped):
    """Both kinds: a refused parameter fails fmi2ExitInitializationMode; set back to a state taken before it, the
    FMU initialises with its defaults and then steps on, every step (found by a review: the failure stuck)."""
    python, native = _pair(twins, unzipped, 2, "ComanipController")
    try:
        for host in (python, native):
            state = host.fmu.getFMUstate()  # instantiated
            host.call("init")
            assert host.call("set", "p", 9)[0] == OK
            assert host.call("exitInitializationMode")[0] == ERROR  # parameter p = 9 is out of range
            host.fmu.setFMUstate(state)
            host.fmu.freeFMUstate(state)
            host.call("init")
            assert host.call("exitInitializationMode")[0] == OK
            statuses = [host.call("doStep", k * H, H)[0] for k in range(5)]
            assert statuses == [OK] * 5, [m for m in host.log() if m[0] == ERROR][-1:]
    finally:
        python.free()
        native.free()


@pytest.mark.parametrize("fmi", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
@pytest.mark.parametrize("model", MODELS)
def test_an_fmu_state_restores_the_run_and_the_state_machine(twins, unzipped, fmi, model):
    python, native = _pair(twins, unzipped, fmi, model)
    outs = {}
    try:
        for kind, host in (("python", python), ("native", native)):
            in_names, out_names = _io(host)
            host.call("init")
            host.set_values(PARAMETERS[model])
            host.call("exitInitializationMode")
            rng = np.random.default_rng(5)
            inputs = _inputs(model, rng, 60)

            def run(k0, k1, host=host, in_names=in_names, out_names=out_names, inputs=inputs):
                rows = []
                for k in range(k0, k1):
                    host.set_values({n: float(inputs[n][k]) for n in in_names})
                    assert host.call("doStep", k * H, H)[0] == OK
                    rows.append(host.call("get", tuple(out_names))[1])
                return rows

            run(0, 20)
            state = host.fmu.getFMUstate() if fmi == 2 else host.fmu.getFMUState()
            first = run(20, 40)
            assert host.call("terminate")[0] == OK
            assert host.call("doStep", 40 * H, H)[0] == ERROR  # terminated
            (host.fmu.setFMUstate if fmi == 2 else host.fmu.setFMUState)(state)  # back at step 20, stepping
            again = run(20, 40)
            if fmi == 2:
                host.fmu.freeFMUstate(state)
            else:
                host.fmu.freeFMUState(state)
                if kind == "native":  # fmi3FreeFMUState sets the caller's pointer to NULL (pythonfmu3 does not)
                    assert not state
            assert _same_bits(again, first)
            outs[kind] = first
            assert not [m for m in host.log() if m[0] == ERROR and "terminate" not in m[1].lower()], host.log()
    finally:
        python.free()
        native.free()
    assert _same_bits(outs["native"], outs["python"])


@pytest.mark.parametrize("fmi", [2, 3], ids=["FMI 2.0", "FMI 3.0"])
def test_several_instances_in_one_process_keep_their_own_values(twins, unzipped, fmi):
    """Three native controllers at once, stepped in turn with their own parameters and inputs (no globals): each
    equals a pythonfmu controller run alone with the same."""
    model = "ComanipController"
    python, native = twins[fmi][model]
    phis = (2.0, 3.0, 4.0)
    natives = [Host(native, unzipped[native], fmi, f"c{i}") for i in range(3)]
    rng = np.random.default_rng(11)
    inputs = [_inputs(model, rng, 200) for _ in phis]
    rows = [[] for _ in phis]
    try:
        for host, phi in zip(natives, phis):
            host.call("init")
            host.set_values({"Phi": phi})
            host.call("exitInitializationMode")
        in_names, out_names = _io(natives[0])
        for k in range(200):
            for i, host in enumerate(natives):
                host.set_values({n: float(inputs[i][n][k]) for n in in_names})
                assert host.call("doStep", k * H, H)[0] == OK
                rows[i].append(host.call("get", tuple(out_names))[1])
    finally:
        for host in natives:
            host.free()
    for i, phi in enumerate(phis):
        alone = Host(python, unzipped[python], fmi, f"c{i}")
        try:
            alone.call("init")
            alone.set_values({"Phi": phi})
            alone.call("exitInitializationMode")
            want = []
            for k in range(200):
                alone.set_values({n: float(inputs[i][n][k]) for n in in_names})
                alone.call("doStep", k * H, H)
                want.append(alone.call("get", tuple(out_names))[1])
        finally:
            alone.free()
        assert _same_bits(rows[i], want), i
    assert not _same_bits(rows[0], rows[2])  # and the instances did differ


# ------------------------------------------------------------------ bad calls: the same refusals

INIT2 = [("setupExperiment",), ("enterInitializationMode",), ("exitInitializationMode",)]
INIT3 = [("enterInitializationMode",), ("exitInitializationMode",)]
NAN = math.nan


def _bad_calls(fmi):
    """(name, model, calls): every call but the last succeeds; the last is refused by both kinds of FMU."""
    init = INIT2 if fmi == 2 else INIT3
    step = ("doStep", 0.0, H)
    cases = []
    for model, fixed, output, inp in (("ComanipPlant", "l1", "x", "tau1"), ("ComanipHuman", "K", "F_H_x", "x"),
                                      ("ComanipController", "l1", "tau1", "q1")):
        short = model[len("Comanip"):]
        cases += [
            (f"{short}: unknown vr set", model, [*init, ("set", 99999, 1.0, "Real")]),
            (f"{short}: unknown vr get", model, [*init, ("get", 99999, None, "Real")]),
            (f"{short}: a known and an unknown vr get", model, [*init, ("get", (output, 2**32 - 1), None, "Real")]),
            (f"{short}: unknown vr getInteger", model, [*init, ("get", 2**31, None, "Integer")]),
            (f"{short}: getInteger of a Real", model, [*init, ("get", fixed, None, "Integer")]),
            (f"{short}: setInteger of a Real", model, [*init, ("set", fixed, 1, "Integer")]),
            (f"{short}: getBoolean", model, [*init, ("get", 0, None, "Boolean")]),
            (f"{short}: setBoolean", model, [*init, ("set", 99, True, "Boolean")]),
            (f"{short}: getString", model, [*init, ("get", 1, None, "String")]),
            (f"{short}: an output set", model, [*init, ("set", output, 1.0)]),
            (f"{short}: an input and an output set", model, [*init, ("set", (inp, output), (1.0, 2.0))]),
            (f"{short}: a fixed parameter after init", model, [*init, ("set", fixed, 0.7)]),
            (f"{short}: a fixed parameter after a step", model, [*init, step, ("set", fixed, 0.7)]),
            (f"{short}: step h < 0", model, [*init, ("doStep", 0.0, -H)]),
            (f"{short}: step h = 0", model, [*init, ("doStep", 0.0, 0.0)]),
            (f"{short}: step h = NaN", model, [*init, ("doStep", 0.0, NAN)]),
            (f"{short}: step h = inf", model, [*init, ("doStep", 0.0, math.inf)]),
            (f"{short}: time goes back", model, [*init, step, ("doStep", H, H), step]),
            (f"{short}: time jumps", model, [*init, step, ("doStep", 0.5, H)]),
            (f"{short}: doStep before init", model, [step]),
            (f"{short}: doStep in initialisation mode", model, [init[0], *([init[1]] if fmi == 2 else []), step]),
            (f"{short}: doStep after terminate", model, [*init, step, ("terminate",), ("doStep", H, H)]),
            (f"{short}: NaN input", model, [*init, ("set", inp, NAN), step]),
        ]
        if fmi == 2:
            cases += [
                (f"{short}: getReal before init", model, [("get", output)]),
                (f"{short}: setupExperiment startTime NaN", model, [("setupExperiment", NAN)]),
                (f"{short}: setupExperiment stopTime < startTime", model, [("setupExperiment", 1.0, 0.5)]),
                (f"{short}: setupExperiment after init", model, [*init, ("setupExperiment",)]),
                (f"{short}: enterInitializationMode twice", model, [*init[:2], ("enterInitializationMode",)]),
                (f"{short}: exitInitializationMode twice", model, [*init, ("exitInitializationMode",)]),
                (f"{short}: terminate before init", model, [("terminate",)]),
                (f"{short}: terminate twice", model, [*init, ("terminate",), ("terminate",)]),
                (f"{short}: setReal after terminate", model, [*init, ("terminate",), ("set", inp, 1.0)]),
                (f"{short}: cancelStep", model, [*init, ("cancelStep",)]),
            ]
        else:
            cases += [(f"{short}: time set", model, [*init, ("set", "time", 1.0)])]
    cases += [
        ("Controller: mode = 7 before init", "ComanipController",
         [init[0], *([init[1]] if fmi == 2 else []), ("set", "mode", 7), ("exitInitializationMode",)]),
        ("Controller: mode = 7 after init", "ComanipController", [*init, ("set", "mode", 7)]),
        ("Controller: setReal of an Integer", "ComanipController", [*init, ("set", "mode", 0.0, "Real")]),
        ("Controller: T = 1e308", "ComanipController",
         [init[0], *([init[1]] if fmi == 2 else []), ("set", "T", 1e308), ("exitInitializationMode",)]),
        ("Controller: doStep after a refused init", "ComanipController",
         [init[0], *([init[1]] if fmi == 2 else []), ("set", "h", -1.0), ("exitInitializationMode",), step]),
        ("Controller: not a whole multiple of h", "ComanipController", [*init, ("doStep", 0.0, 1.5e-4)]),
        ("Controller: doStep(0, 1e308)", "ComanipController", [*init, ("doStep", 0.0, 1e308)]),
        ("Controller: Phi = -1 retuned", "ComanipController", [*init, step, ("set", "Phi", -1.0), ("doStep", H, H)]),
        ("Human: F_max = -1 retuned", "ComanipHuman", [*init, step, ("set", "F_max", -1.0), ("doStep", H, H)]),
        ("Human: T_p = 0 at init", "ComanipHuman",
         [init[0], *([init[1]] if fmi == 2 else []), ("set", "T_p", 0.0), ("exitInitializationMode",)]),
        ("Plant: substeps = 0 at init", "ComanipPlant",
         [init[0], *([init[1]] if fmi == 2 else []), ("set", "substeps", 0), ("exitInitializationMode",)]),
    ]
    return cases


def _call_of(host, call):
    what, *args = call
    if what in ("get", "set") and len(args) >= 3:
        names, value, kind = args[0], args[1], args[2]
        return host.call(what, names, value, kind) if what == "set" else host.call(what, names, None, kind)
    return host.call(what, *args)


CASES = [(fmi, *case) for fmi in (2, 3) for case in _bad_calls(fmi)]


@pytest.mark.parametrize("fmi,name,model,calls", CASES, ids=[f"FMI {c[0]}.0: {c[1]}" for c in CASES])
def test_a_bad_call_is_refused_the_same_way(twins, unzipped, fmi, name, model, calls):
    python, native = _pair(twins, unzipped, fmi, model, "careless")
    answers = []
    try:
        for host in (python, native):
            answers.append([_call_of(host, call) for call in calls])
    finally:
        python.free()
        native.free()
    before = [(status, log) for status, _, log in answers[0][:-1]]
    assert [(status, log) for status, _, log in answers[1][:-1]] == before  # the calls before it: the same answers
    (status_p, _, log_p), (status_n, _, log_n) = answers[0][-1], answers[1][-1]
    assert status_p == ERROR, log_p  # the pythonfmu FMU refuses
    assert (status_n, log_n) == (status_p, log_p)
    assert log_n and all(text.startswith("careless: ") and category.startswith("comanip.")
                         for status, text, category in log_n if status == ERROR), log_n


# FMI 3.0: what the pythonfmu3 FMU lets through or answers in its own words, the native FMU refuses with fmi3Error
# (docs/native-twins.md, "The FMI layer": the differences)
STATE_MACHINE3 = [
    ("getFloat64 before init", [("get", "x", None, "Real")], "fmi3GetFloat64 is not allowed in state Instantiated"),
    ("enterInitializationMode twice", [("enterInitializationMode",), ("enterInitializationMode",)],
     "fmi3EnterInitializationMode is not allowed in state Initialization Mode"),
    ("exitInitializationMode before entering it", [("exitInitializationMode",)],
     "fmi3ExitInitializationMode is not allowed in state Instantiated"),
    ("terminate before init", [("terminate",)], "fmi3Terminate is not allowed in state Instantiated"),
    ("terminate twice", [*INIT3, ("terminate",), ("terminate",)], "fmi3Terminate is not allowed in state Terminated"),
    ("setFloat64 after terminate", [*INIT3, ("terminate",), ("set", "tau1", 1.0)],
     "fmi3SetFloat64 is not allowed in state Terminated"),
    ("enterInitializationMode with startTime NaN", [("enterInitializationMode", NAN)], "startTime = nan s"),
    ("getFloat32", [*INIT3, ("getFloat32", [0])], "fmi3GetFloat32 is not supported"),
    ("setUInt64", [*INIT3, ("setUInt64", [0], [1])], "fmi3SetUInt64 is not supported"),
    ("getClock", [*INIT3, ("getClock", [0])], "fmi3GetClock is not supported"),
    ("enterEventMode", [*INIT3, ("enterEventMode",)], "fmi3EnterEventMode is not supported"),
    ("getDirectionalDerivative", [*INIT3, ("getDirectionalDerivative", [0], [1], [1.0])],
     "fmi3GetDirectionalDerivative is not supported"),
    ("serializeFMUState", [*INIT3, ("serializeFMUState", None)], "fmi3SerializedFMUStateSize is not supported"),
]


@pytest.mark.parametrize("name,calls,words", STATE_MACHINE3, ids=[c[0] for c in STATE_MACHINE3])
def test_fmi3_the_native_fmu_keeps_the_state_machine_and_refuses_what_it_does_not_support(twins, unzipped, name,
                                                                                           calls, words):
    native = twins[3]["ComanipPlant"][1]
    host = Host(native, unzipped[native], 3, "careless")
    try:
        for call in calls[:-1]:
            assert _call_of(host, call)[0] == OK, call
        what, *args = calls[-1]
        if what in ("get", "set", "enterInitializationMode", "terminate", "exitInitializationMode"):
            status, _, log = _call_of(host, calls[-1])
        else:  # fmpy's own wrappers of the calls the FMU does not support
            status, _, log = host.call(what, *args)
    finally:
        host.free()
    assert status == ERROR, log
    assert [m for m in log if m[0] == ERROR] and all(m[1].startswith("careless: ") for m in log), log
    assert any(words in m[1] for m in log), log


# ------------------------------------------------------------------ instantiation: GUID, token, resources


def _guid_free(log, *guids):
    """The log with the FMUs' own GUIDs replaced (the native FMU's is a hash of its sources)."""
    out = []
    for status, text, category in log:
        for g in guids:
            text = text.replace(g, "<GUID>")
        out.append((status, text, category))
    return out


def test_fmi2_a_wrong_guid_is_refused_the_same_way(twins, unzipped):
    logs = []
    for path in twins[2]["ComanipController"]:
        host = Host(path, unzipped[path], 2, "careless", guid="{00000000-0000-0000-0000-000000000000}",
                    instantiate=False)
        with pytest.raises(Exception, match="Failed to instantiate"):
            host.instantiate()
        logs.append(_guid_free(host.log(), host.md.guid))
        host.fmu.freeLibrary()
    assert logs[1] == logs[0] and len(logs[0]) == 1, logs
    assert logs[0][0][1].startswith("careless: fmi2Instantiate: fmuGUID {00000000-")


def test_fmi3_a_wrong_instantiation_token_is_refused(twins, unzipped):
    """pythonfmu3 does not read the token (a difference); the native FMU refuses a token of another build."""
    path = twins[3]["ComanipController"][1]
    host = Host(path, unzipped[path], 3, "careless", guid="{00000000-0000-0000-0000-000000000000}", instantiate=False)
    with pytest.raises(Exception, match="Failed to instantiate"):
        host.instantiate()
    assert [(m[0], m[2]) for m in host.log()] == [(ERROR, "comanip.call")]
    assert host.log()[0][1].startswith("careless: fmi3InstantiateCoSimulation: instantiationToken {00000000-")
    host.fmu.freeLibrary()


BAD_LOCATIONS = ["http://example.com/resources", "file://otherhost/tmp/resources", "relative/resources",
                 "file:///no/such/folder/resources", ""]


@pytest.mark.parametrize("location", BAD_LOCATIONS)
def test_fmi2_a_bad_resource_location_is_refused_the_same_way(twins, unzipped, location):
    from fmpy.fmi2 import fmi2CallbackFunctions  # noqa: F401 (the callbacks' type)

    logs, components = [], []
    for path in twins[2]["ComanipHuman"]:
        host = Host(path, unzipped[path], 2, "careless", instantiate=False)
        component = host.fmu.fmi2Instantiate(b"careless", 1, host.md.guid.encode(), location.encode(),
                                             ctypes.byref(host.callbacks), 0, 0)
        components.append(component)
        logs.append(host.log())
        host.fmu.freeLibrary()
    assert components == [None, None]
    assert logs[1] == logs[0] and len(logs[0]) == 1 and logs[0][0][0] == ERROR, logs


def test_fmi3_a_resource_path_that_is_no_folder_is_refused(twins, unzipped, tmp_path):
    from fmpy.fmi3 import fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

    path = twins[3]["ComanipHuman"][1]
    host = Host(path, unzipped[path], 3, "careless", instantiate=False)
    seen = []
    callback = fmi3LogMessageCallback(lambda env, status, category, message: seen.append((status, message.decode())))
    for bad in (str(tmp_path / "none") + "/", str(tmp_path / "file.txt")):
        (tmp_path / "file.txt").write_text("not a folder")
        component = host.fmu.fmi3InstantiateCoSimulation(b"careless", host.md.guid.encode(), bad.encode(), 0, 0, 0, 0,
                                                         None, 0, None, callback,
                                                         fmi3IntermediateUpdateCallback())
        assert not component
        assert seen[-1] == (ERROR, f"careless: fmi3InstantiateCoSimulation: resourcePath {bad} is not a folder "
                                   "(FMI 3.0: the absolute path of the FMU's resources folder, ending with a "
                                   "separator)")
    host.fmu.freeLibrary()


def test_the_messages_name_numbers_as_python_writes_them(twins, unzipped):
    """repr of the time and step in a refusal, e.g. 'communication step 1.5e-05 s at t = 0.0001 s' (C's printf would
    write 1.5e-05 and 0.0001 too, but not 1e+22 or 100000.0): a few values beyond %g's reach."""
    python, native = _pair(twins, unzipped, 2, "ComanipHuman", "careless")
    try:
        answers = []
        for host in (python, native):
            for call in INIT2:
                host.call(*call)
            host.call("doStep", 0.0, 123456.789)
            answers.append([host.call("doStep", t, 1e-4)[2] for t in (1e22, 1e16, 0.1 + 0.2, -0.0, 5e-324)])
    finally:
        python.free()
        native.free()
    assert answers[1] == answers[0]
    assert re.search(r"t = 1e\+22 s", answers[0][0][0][1]), answers[0]


# (query, status kind): pythonfmu's answer (status, words); fmi2LastSuccessfulTime 2, fmi2Terminated 3
STATUS_QUERIES = [("getStatus", 0, ERROR, "FMI function not supported: fmi2GetStatus"),
                  ("getRealStatus", 0, 2, "Invalid status inquiry for fmi2GetRealStatus"),
                  ("getIntegerStatus", 0, 2, "FMI function not supported: fmi2GetIntegerStatus"),
                  ("getBooleanStatus", 0, 2, "FMI function not supported: fmi2GetBooleanStatus"),
                  ("getStringStatus", 0, 2, "FMI function not supported: fmi2GetStringStatus"),
                  ("getBooleanStatus", 3, OK, None), ("getRealStatus", 2, OK, None)]


@pytest.mark.parametrize("query,kind,status,words", STATUS_QUERIES, ids=[f"{q}({k})" for q, k, _, _ in STATUS_QUERIES])
def test_fmi2_the_status_queries_are_answered_as_pythonfmu_answers_them(twins, unzipped, query, kind, status, words):
    """The same statuses; pythonfmu (cppfmu) logs its words with no instance name and no category, the native FMU
    the same words after "<instanceName>: ", under comanip.call.  fmi2Terminated is false for both; the
    fmi2LastSuccessfulTime the native FMU answers is where its last step ended (pythonfmu's: NaN)."""
    python, native = _pair(twins, unzipped, 2, "ComanipController", "careless")
    answers = []
    try:
        for host in (python, native):
            for call in INIT2 + [("doStep", 0.0, H), ("doStep", H, H)]:
                host.call(*call)
            answers.append(host.call(query, kind))
    finally:
        python.free()
        native.free()
    (status_p, value_p, log_p), (status_n, value_n, log_n) = answers
    assert status_p == status_n == status
    if words is None:
        assert log_p == log_n == []
        assert value_n == (False if query == "getBooleanStatus" else 2 * H)
        assert value_p is False if query == "getBooleanStatus" else math.isnan(value_p)
    else:
        assert log_p == [(status, words, "")]
        assert log_n == [(status, f"careless: {words}", "comanip.call")]


def test_fmi3_null_arrays_and_a_wrong_number_of_values_are_refused(twins, unzipped):
    """pythonfmu3 checks neither (it reads or writes past the host's array); the native FMU refuses both."""
    from fmpy.fmi3 import fmi3Float64, fmi3ValueReference

    path = twins[3]["ComanipController"][1]
    host = Host(path, unzipped[path], 3, "careless")
    f = host.fmu
    try:
        for call in INIT3:
            host.call(*call)
        vrs = (fmi3ValueReference * 2)(host.vr("tau1"), host.vr("tau2"))
        values = (fmi3Float64 * 2)(7.0, 7.0)
        calls = [(f.fmi3GetFloat64, (f.component, vrs, 2, values, 1), "nValues = 1 for nValueReferences = 2"),
                 (f.fmi3SetFloat64, (f.component, vrs, 2, values, 3), "nValues = 3 for nValueReferences = 2"),
                 (f.fmi3GetFloat64, (f.component, None, 2, values, 2), "valueReferences[] is NULL for 2 variables"),
                 (f.fmi3SetFloat64, (f.component, vrs, 2, None, 2), "values[] is NULL for 2 variables")]
        for function, args, words in calls:
            before = len(host.log())
            with pytest.raises(FMICallException) as info:
                function(*args)
            assert info.value.status == ERROR
            log = host.log()[before:]
            assert len(log) == 1 and log[0][1].startswith("careless: ") and words in log[0][1], log
            assert list(values) == [7.0, 7.0]  # nothing was read
        assert host.call("get", ("tau1", "tau2"))[0] == OK
    finally:
        host.free()


def test_a_state_of_another_native_fmu_is_refused_and_changes_nothing(twins, unzipped):
    """An FMUstate of the plant handed to the controller (one host, two native FMUs) is refused with fmi2Error and a
    message; the controller then steps on as before (its model struct has another size: it is never copied)."""
    plant = Host(twins[2]["ComanipPlant"][1], unzipped[twins[2]["ComanipPlant"][1]], 2, name="plant")
    controller = Host(twins[2]["ComanipController"][1], unzipped[twins[2]["ComanipController"][1]], 2, name="ctl")
    try:
        for host in (plant, controller):
            host.call("init")
            assert host.call("exitInitializationMode")[0] == OK
        foreign = plant.fmu.getFMUstate()
        status, _, messages = controller.call("setFMUstate", foreign)
        assert status == ERROR
        assert any("was not made by this FMU (ComanipController)" in m[1] for m in messages), messages
        assert [controller.call("doStep", k * H, H)[0] for k in range(3)] == [OK] * 3
        plant.fmu.freeFMUstate(foreign)
    finally:
        plant.free()
        controller.free()
