"""The three FMUs through fmpy: validity, equality with the numerical core, errors, reset, state, robustness."""

import os
import subprocess
import sys

import numpy as np
import pytest
from comanip.orchestrator.cosim.closed_loop import OUTPUTS, simulate_closed_loop
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from tests.fmu_driver import Driven

NAMES = ("ComanipPlant", "ComanipHuman", "ComanipController")
# fmu-manipulation-toolbox's console script, from this interpreter's own scripts folder (no venv activation needed)
FMUTOOL = os.path.join(os.path.dirname(sys.executable), "fmutool")
STEPS = 3000  # 0.3 s


@pytest.fixture(scope="module")
def core():
    return simulate_closed_loop(stop_time=STEPS * 1e-4)


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_no_problems(fmus, name):
    assert validate_fmu(str(fmus[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_units_descriptions_and_flags(fmus, name):
    md = read_model_description(str(fmus[name]))
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, v.name
    assert md.defaultExperiment.stepSize == "0.0001" or float(md.defaultExperiment.stepSize) == 1e-4
    assert float(md.defaultExperiment.stopTime) == 10.0
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate is True
    assert cs.canHandleVariableCommunicationStepSize is (name != "ComanipController")
    out = subprocess.run([sys.executable, "-m", "fmpy.command_line", "info", str(fmus[name])],
                         capture_output=True, text=True)
    if out.returncode != 0:  # older fmpy: the console entry point only
        out = subprocess.run([sys.executable, "-m", "fmpy", "info", str(fmus[name])], capture_output=True, text=True)
    assert out.returncode == 0
    # fmpy shows every input and output with its unit (one each, per FMU)
    line = {"ComanipPlant": "tau1", "ComanipHuman": "F_H_x", "ComanipController": "q1"}[name]
    unit = {"ComanipPlant": "N.m", "ComanipHuman": "N", "ComanipController": "rad"}[name]
    rows = [r.split() for r in out.stdout.splitlines() if r.split()[:1] == [line]]
    assert len(rows) == 1 and unit in rows[0], out.stdout


@pytest.mark.parametrize("name", NAMES)
def test_fmutool_check_passes(fmus, name):
    out = subprocess.run([FMUTOOL, "-input", str(fmus[name]), "-check"], capture_output=True, text=True)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert "No semantic error" in text and "compliant with FMI-2.0" in text


def _driven_equals_core(path, core, inputs, outputs, at_init=None, parameters=None):
    d = Driven(path, inputs_at_init=at_init, parameters=parameters)
    try:
        got = d.run({n: core[s][:STEPS] for n, s in inputs.items()}, outputs)
    finally:
        d.close()
    return got


def test_plant_alone_reproduces_core(fmus, core):
    inputs = {"tau1": "Controller.tau1", "tau2": "Controller.tau2", "F_H_x": "Human.F_H_x", "F_H_y": "Human.F_H_y"}
    outs = list(OUTPUTS["Plant"])
    got = _driven_equals_core(fmus["ComanipPlant"], core, inputs, outs)
    want = np.column_stack([core[f"Plant.{n}"][1:STEPS + 1] for n in outs])
    assert np.abs(got - want).max() < 1e-12


def test_human_alone_reproduces_core(fmus, core):
    inputs = {"x": "Plant.x", "y": "Plant.y"}
    outs = list(OUTPUTS["Human"])
    got = _driven_equals_core(fmus["ComanipHuman"], core, inputs, outs,
                              at_init={"x": core["Plant.x"][0], "y": core["Plant.y"][0]})
    want = np.column_stack([core[f"Human.{n}"][:STEPS] for n in outs])
    assert np.abs(got - want).max() < 1e-12


def test_controller_alone_reproduces_core(fmus, core):
    # the core loop is Gauss-Seidel: no host delay (the FMU's default delay_steps is 1, for Jacobi-like hosts)
    inputs = {n: f"Plant.{n}" for n in ("q1", "q2", "dq1", "dq2")}
    outs = list(OUTPUTS["Controller"])
    got = _driven_equals_core(fmus["ComanipController"], core, inputs, outs, parameters={"delay_steps": 0})
    want = np.column_stack([core[f"Controller.{n}"][:STEPS] for n in outs])
    assert np.abs(got - want).max() < 1e-12
    assert set(np.unique(got[:, outs.index("phase")])) == {0.0, 1.0}


def test_controller_alone_with_its_defaults_reproduces_the_jacobi_core(fmus):
    # A Jacobi loop applies the output one step later: the FMU's default delay_steps = 1 is that loop's.
    jacobi = simulate_closed_loop(stop_time=STEPS * 1e-4, scheme="jacobi")
    inputs = {n: f"Plant.{n}" for n in ("q1", "q2", "dq1", "dq2")}
    outs = list(OUTPUTS["Controller"])
    got = _driven_equals_core(fmus["ComanipController"], jacobi, inputs, outs)
    # a Jacobi row at t_k holds the outputs computed at t_{k-1}: the FMU's step k is row k + 1
    want = np.column_stack([jacobi[f"Controller.{n}"][1:STEPS + 1] for n in outs])
    assert np.abs(got - want).max() < 1e-12


def test_all_three_and_two_controllers_independent(fmus, core):
    """Two controller instances with different Phi and the other FMUs, all in one process."""
    q = {n: core[f"Plant.{n}"][:STEPS] for n in ("q1", "q2", "dq1", "dq2")}
    a = Driven(fmus["ComanipController"], "ctrl_a", parameters={"delay_steps": 0})
    b = Driven(fmus["ComanipController"], "ctrl_b", parameters={"Phi": 1.0, "delay_steps": 0})
    p = Driven(fmus["ComanipPlant"], "plant")
    hu = Driven(fmus["ComanipHuman"], "human")
    try:
        ra = a.run(q, ["F_R_x", "F_hat_x"])
        rb = b.run(q, ["F_R_x", "F_hat_x"])
        p.run({"tau1": np.zeros(10), "tau2": np.zeros(10), "F_H_x": np.ones(10), "F_H_y": np.zeros(10)}, ["x"])
        hu.run({"x": np.zeros(10), "y": np.zeros(10)}, ["F_H_x"])
    finally:
        for d in (a, b, p, hu):
            d.close()
    want = core["Controller.F_R_x"][:STEPS]
    assert np.abs(ra[:, 0] - want).max() < 1e-12
    assert np.array_equal(ra[:, 1], rb[:, 1])  # same estimate ...
    amp = core["Controller.phase"][:STEPS] == 1
    psi_b = 3.0  # eq. 31 with Phi = 1, T = 10 ms, T0 = 5 ms: (0.01 + 0.005) / 0.005
    assert np.allclose(rb[amp, 0], psi_b * rb[amp, 1])  # ... scaled by its own Psi = 3
    assert np.allclose(ra[amp, 0], 7.0 * ra[amp, 1])


@pytest.mark.parametrize("param, value, words", [
    ("T0", 0.02, "parameter T0 = 0.02 is out of range: allowed 0 < T0 < T"),
    ("K_1", -20.0, "parameter K_1 = -20.0 is out of range"),
    ("mode", 3, "parameter mode = 3"),
    ("delay_steps", 7, "parameter delay_steps = 7 is out of range: allowed an integer in [0, 4]"),
    ("F_H_max", -1.0, "parameter F_H_max = -1.0 is out of range: allowed > 0"),
])
def test_bad_parameter_fails_with_named_message(fmus, param, value, words):
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    messages = []

    def logger(component, instance, status, category, message):
        messages.append((status, message.decode()))

    with pytest.raises(FMICallException) as info:
        simulate_fmu(str(fmus["ComanipController"]), start_values={param: value}, stop_time=0.001,
                     logger=logger, fmi_call_logger=None)
    assert "status 3 (error)" in str(info.value)
    assert any(s == 3 and words in m for s, m in messages), messages


def test_step_at_singular_jacobian_is_an_error_with_message(fmus):
    from fmpy.fmi1 import FMICallException

    d = Driven(fmus["ComanipController"])
    try:
        d.set("q1", 0.4)
        d.set("q2", 0.4)
        with pytest.raises(FMICallException, match="status 3"):
            d.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-4)
    finally:
        d.fmu.freeInstance()


def test_reset_and_reinstantiate_repeat_the_run(fmus, core):
    inputs = {n: core[f"Plant.{n}"][:500] for n in ("q1", "q2", "dq1", "dq2")}
    d = Driven(fmus["ComanipController"])
    first = d.run(inputs, ["tau1", "F_hat_y"])
    d.fmu.reset()
    d.initialise()
    again = d.run(inputs, ["tau1", "F_hat_y"])
    d.close()
    e = Driven(fmus["ComanipController"], unzipdir=d.unzipdir)
    third = e.run(inputs, ["tau1", "F_hat_y"])
    e.close()
    assert np.array_equal(first, again) and np.array_equal(first, third)


def test_get_set_fmu_state_rollback(fmus, core):
    n = 1000
    inputs = {"tau1": "Controller.tau1", "tau2": "Controller.tau2", "F_H_x": "Human.F_H_x", "F_H_y": "Human.F_H_y"}
    table = {k: core[v][:n] for k, v in inputs.items()}
    d = Driven(fmus["ComanipPlant"])
    try:
        d.run({k: v[:400] for k, v in table.items()}, ["x"])
        state = d.fmu.getFMUstate()
        ahead = d.run({k: v[400:n] for k, v in table.items()}, ["x", "y", "dq1"], first_step=400)
        d.fmu.setFMUstate(state)  # back at t = 0.04 s: the clock comes back with the state
        replay = d.run({k: v[400:n] for k, v in table.items()}, ["x", "y", "dq1"], first_step=400)
        d.fmu.freeFMUstate(state)
    finally:
        d.close()
    assert np.array_equal(ahead, replay)
    assert np.abs(ahead[:, 0] - core["Plant.x"][401:n + 1]).max() < 1e-12


# each FMU's inputs from the core run (column names), as the FMUs alone take them
CORE_INPUTS = {
    "ComanipPlant": {"tau1": "Controller.tau1", "tau2": "Controller.tau2", "F_H_x": "Human.F_H_x",
                     "F_H_y": "Human.F_H_y"},
    "ComanipHuman": {"x": "Plant.x", "y": "Plant.y"},
    "ComanipController": {n: f"Plant.{n}" for n in ("q1", "q2", "dq1", "dq2")},
}


def _mixed_run(path, core, name, steps=600):
    """Direct steps with calls that pythonfmu serves between them: (each step's outputs, what those calls read,
    what they should have read)."""
    d = Driven(path)
    try:
        reals = [v for v in d.md.modelVariables if v.type == "Real"]
        outs = [v.name for v in reals if v.causality == "output"]
        ins = list(CORE_INPUTS[name])
        parameter = next(v.name for v in reals if v.causality == "parameter")
        table = np.column_stack([core[CORE_INPUTS[name][n]][:steps] for n in ins])
        rows, seen, expected, state = [], [], [], None
        for k, row in enumerate(table):
            d.fmu.setReal([d.vr[n] for n in ins], list(row))
            d.fmu.doStep(currentCommunicationPoint=k * 1e-4, communicationStepSize=1e-4)
            rows.append(d.get(outs))
            if k % 7 == 3:  # a getReal with a parameter in it is pythonfmu's: the slave's attributes answer
                seen.append(d.get(outs + ins + [parameter])[:-1])
                expected.append(rows[-1] + list(row))
            if k == 200:
                state, at_state = d.fmu.getFMUstate(), rows[-1]
            if k == 260:  # back to step 200's end: the state holds the outputs the direct path had then
                d.fmu.setFMUstate(state)
                d.fmu.freeFMUstate(state)
                seen.append(d.get(outs))
                expected.append(at_state)
                break  # the run goes on from step 200's end
        # on from step 200's end, with the inputs of steps 201 ..
        for k, row in enumerate(table[201:], start=201):
            d.fmu.setReal([d.vr[n] for n in ins], list(row))
            d.fmu.doStep(currentCommunicationPoint=k * 1e-4, communicationStepSize=1e-4)
            rows.append(d.get(outs))
    finally:
        d.close()
    return np.array(rows), seen, expected


@pytest.mark.parametrize("name", NAMES)
def test_calls_through_pythonfmu_between_direct_steps_see_the_direct_paths_values(fmus, core, name, monkeypatch):
    """The shim's direct path gives the slave its steps' inputs and outputs only when a call that pythonfmu
    serves needs them.  Such calls between direct steps (a getReal that names a parameter, getFMUstate and
    setFMUstate) read what the direct path's own getReal reads, and the whole run equals one served by
    pythonfmu alone, bit for bit."""
    runs = {}
    for direct in ("1", "0"):
        monkeypatch.setenv("COMANIP_SHIM_DIRECT", direct)
        rows, seen, expected = _mixed_run(fmus[name], core, name)
        assert len(seen) > 30 and seen == expected, direct
        runs[direct] = rows
    assert runs["1"].shape == (261 + 399, len(runs["1"][0])) and np.array_equal(runs["1"], runs["0"])


def test_two_hundred_instantiate_simulate_free_cycles(fmus):
    from fmpy import extract

    dirs = {n: extract(str(fmus[n])) for n in NAMES}
    for i in range(200):
        name = NAMES[i % 3]
        d = Driven(fmus[name], f"cycle{i}", unzipdir=dirs[name],
                   inputs_at_init={"q1": 0.5, "q2": 2.0} if name == "ComanipController" else None)
        steps = {"ComanipPlant": {"tau1": np.zeros(5)}, "ComanipHuman": {"x": np.zeros(5)},
                 "ComanipController": {"q1": np.full(5, 0.5), "q2": np.full(5, 2.0)}}[name]
        out = d.run(steps, [list(OUTPUTS[{"ComanipPlant": "Plant", "ComanipHuman": "Human",
                                         "ComanipController": "Controller"}[name]])[0]])
        d.close()
        assert np.all(np.isfinite(out))


CHILD = r"""
import sys
import numpy as np
sys.path.insert(0, {root!r})
from tests.fmu_driver import Driven
paths = {paths!r}
ds = [Driven(paths["ComanipPlant"], "p"), Driven(paths["ComanipHuman"], "h"),
      Driven(paths["ComanipController"], "c", inputs_at_init={{"q1": 0.5, "q2": 2.0}})]
x = ds[0].run({{"tau1": np.zeros(20), "F_H_x": np.ones(20)}}, ["x"])
f = ds[1].run({{"x": x[:, 0]}}, ["F_H_x"])
t = ds[2].run({{"q1": np.full(20, 0.5), "q2": np.full(20, 2.0)}}, ["tau1"])
for d in ds:
    d.close()
print("ok", float(x[-1, 0]), float(f[-1, 0]), float(t[-1, 0]))
"""


def test_ten_fresh_processes_exit_zero(fmus, tmp_path):
    """Ten processes that load the three FMUs exit 0 with the same output (the 50-process stress of the same
    property, through comanip run, and its valgrind check: tests/test_exit_stress.py, marked slow)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(root=root, paths={k: str(v) for k, v in fmus.items()}))
    failures, outputs = [], set()
    for _batch in range(5):  # two at a time: the machine has two cores
        procs = [subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True) for _ in range(2)]
        for p in procs:
            out, err = p.communicate(timeout=120)
            if p.returncode != 0:
                failures.append((p.returncode, err[-500:]))
            outputs.add(out.strip())
    assert failures == []
    assert len(outputs) == 1 and next(iter(outputs)).startswith("ok")


def test_non_finite_input_is_an_error_with_message(fmus):
    from fmpy.fmi1 import FMICallException

    d = Driven(fmus["ComanipController"])
    try:
        d.set("q1", float("nan"))
        d.set("q2", 2.0)
        with pytest.raises(FMICallException, match="status 3"):
            d.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-4)
    finally:
        d.fmu.freeInstance()
    assert any(m.status == 3 and "non-finite input" in m.text and m.category == "comanip.input" for m in d.messages), \
        d.messages
