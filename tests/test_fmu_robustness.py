"""FMUs any host can rely on (issue 23), through fmpy's low-level API and a native C host.

* Unpacked under any path: spaces, ``%``, ``#``, ``%20``, non-ASCII, right-to-left characters, a name
  that is not UTF-8 (pythonfmu's wrapper decodes only ``%20`` of the resource URI and crashed on the
  rest: the shim decodes it, ``fmus/native/resource_location.c``); ``comanip run`` with TMPDIR there.
* Memory: instantiate/free cycles do not grow the process (pythonfmu's findClass kept every
  instance's script run alive; ``comanip_fmu_support.model_class``); the 1,000-cycle figure is
  ``benchmarks/instance_cycles.py``'s.
* After the FMU's exit handler (a host's static destructor, OMSimulator's) every FMI call returns
  without touching Python (``fmus/native/process_exit.c``).
* The FMI 2.0 answers: a wrong GUID refused, the FMUstate restores the state machine's state,
  ``dependencies`` truthful (per output, the declared inputs are those that move it between two steps:
  none, for every comanip FMU), a host that adds up h
  and clips its last step at its stop time (OMSimulator) runs to its end.  The refused calls
  themselves are cases of the malformed-input gallery (tests/test_malformed_gallery.py, items 23.x).

The tests of what any host relies on run against the native twins too (docs/native-twins.md: ``kind``
"native"), but for the HIL bridge (it has no native twin), ``comanip run`` (the master's ``--native`` is
tested with the CLI) and the exit handler (a pythonfmu matter: the native FMUs have no Python to lose).
"""

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from tests.fmu_cycles import instance_cycles
from tests.fmu_driver import Driven
from tests.native.hostrun import clean_env, run_host
from tests.native_fmus import KINDS, NATIVE_MODELS, native_fmus  # noqa: F401 (native_fmus: a fixture)
from tests.omsimulator_support import oms_times
from tests.optional import c_compiler

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("ComanipPlant", "ComanipHuman", "ComanipController", "ComanipBridge")
H = 1e-4


def _fmus(request, kind):
    """{model identifier: path} of the FMUs of ``kind`` (tests.native_fmus.KINDS)."""
    return request.getfixturevalue("native_fmus" if kind == "native" else "fmus")


def _names(kind):
    return NATIVE_MODELS if kind == "native" else NAMES


# (model, kind) of every FMU of both kinds
RUNS = [(name, kind) for kind in KINDS for name in _names(kind)]

# folder names users' paths contain (the wrapper crashed on all but the first)
FOLDERS = ["a b", "a%b", "a#b", "a%20b", "é", "\u202e", "\u05d0\u05d1", "日本語", os.fsdecode(b"latin1_\xe9")]

PATH_CHILD = r"""
import os, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
folder, fmus = sys.argv[1], sys.argv[2:]
for fmu in fmus:
    md = read_model_description(fmu)
    name = md.coSimulation.modelIdentifier
    d = extract(fmu, unzipdir=os.path.join(folder, name))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=name, instanceName="i")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    if name != "ComanipBridge":  # its initialisation needs a HIL target
        s.exitInitializationMode()
        for k in range(3):
            s.doStep(currentCommunicationPoint=k * 1e-4, communicationStepSize=1e-4)  # raises on fmi2Error
        s.terminate()
    s.freeInstance()
    print("ok", name, flush=True)
"""


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("folder", FOLDERS, ids=[repr(f) for f in FOLDERS])
def test_every_fmu_runs_unpacked_under_any_folder_name(request, kind, tmp_path, folder):
    fmus, names = _fmus(request, kind), _names(kind)
    where = os.path.join(os.fsencode(tmp_path), os.fsencode(folder))
    os.makedirs(where)
    proc = subprocess.run([sys.executable, "-c", PATH_CHILD, where, *(str(fmus[n]) for n in names)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{proc.stdout}\n{proc.stderr[-3000:]}"
    assert proc.stdout.split() == [w for n in names for w in ("ok", n)]


def test_comanip_run_with_its_temporary_folder_under_such_a_name(fmus, tmp_path):
    """The master unpacks the FMUs into TMPDIR: fmpy hands them a percent-encoded URI."""
    special = tmp_path / "dir é #%20 %+ \u202e\u05d0"
    (special / "tmp").mkdir(parents=True)
    env = dict(os.environ, TMPDIR=str(special / "tmp"))
    proc = subprocess.run([sys.executable, "-m", "comanip", "run", "--stop-time", "0.01", "--mode", "es",
                           "--no-plots", "--out", str(special / "out")], capture_output=True, text=True, env=env,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = (special / "out" / "es.csv").read_text().splitlines()
    assert len(rows) == 102  # the header, t_0 .. t_100
    assert list((special / "tmp").iterdir()) == []  # its extraction folders removed


# ------------------------------------------------------------------ memory

@pytest.mark.parametrize("name,kind", RUNS)
def test_two_hundred_instantiate_free_cycles_do_not_grow_the_process(request, name, kind):
    """< 4 MiB per 200 cycles (the issue's 20 MiB per 1,000); before: ~0.3-0.5 MiB per cycle."""
    grew = instance_cycles(_fmus(request, kind)[name], 200)
    assert grew["rss_mib"] < 4.0, grew
    assert grew["sys_path"] == 0  # pythonfmu's sys.path entry of each instance is taken off again


# ------------------------------------------------------------------ after the exit handler

@pytest.fixture(scope="module")
def late_host(tmp_path_factory):
    import fmpy

    exe = tmp_path_factory.mktemp("late_host") / "late_call_host"
    subprocess.run([c_compiler(), "-O2", "-Wall", "-Wextra", "-Werror", f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    "-o", str(exe), str(ROOT / "tests" / "native" / "late_call_host.c"), "-ldl"], check=True,
                   capture_output=True, text=True)
    return exe


@pytest.mark.parametrize("name", ["ComanipPlant", "ComanipController"])
def test_every_fmi_call_after_the_exit_handler_is_a_harmless_no_op(fmus, late_host, name, tmp_path):
    """A native host that terminates and frees its instance after exit() began (OMSimulator does, from a static
    destructor): before, pythonfmu's wrapper took the GIL of a finalised Python (SIGSEGV)."""
    folder = tmp_path / name
    with zipfile.ZipFile(fmus[name]) as z:
        z.extractall(folder)
    guid = read_model_description(str(fmus[name])).guid
    run = run_host([late_host, folder / "binaries" / "linux64" / f"{name}.so", folder, guid], [], lambda: False,
                   env=clean_env(), timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    lines = run.stdout.splitlines()
    assert lines[0] == "main ok" and lines[-1] == "late done", run.stdout
    statuses = dict(line.split()[1:] for line in lines[1:-2])
    ok = {"fmi2Terminate", "fmi2SetDebugLogging"}  # nothing left to terminate: what a host tearing down expects
    assert {f for f, s in statuses.items() if s == "0"} == ok, statuses
    assert statuses.pop("fmi2Instantiate") == "NULL" and statuses.pop("fmi2FreeInstance") == "-1"
    assert all(s == "3" for f, s in statuses.items() if f not in ok), statuses  # fmi2Error: nothing can be served
    assert len(statuses) == 30
    assert lines[-2] == "late log messages 0"  # the host's logger may be gone: nothing is logged


# ------------------------------------------------------------------ FMI 2.0 answers

def _slave(fmu, name="host", guid=None):
    md = read_model_description(str(fmu))
    fmu_ = FMU2Slave(guid=guid or md.guid, unzipDirectory=extract(str(fmu)),
                     modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    from comanip.orchestrator.cosim.master import fmi2_callbacks

    messages = []
    callbacks = fmi2_callbacks(name, messages)
    return fmu_, md, messages, callbacks


@pytest.mark.parametrize("kind", KINDS)
def test_a_wrong_guid_is_refused_at_instantiate_with_a_message(request, kind):
    fmu, md, messages, callbacks = _slave(_fmus(request, kind)["ComanipController"], "careless",
                                          guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(callbacks=callbacks)
    errors = [(text, category) for _, status, text, category in messages if status == 3]
    assert errors == [("careless: fmi2Instantiate: fmuGUID {00000000-0000-0000-0000-000000000000} is not this "
                       f"FMU's GUID {md.guid}: the modelDescription.xml the host read belongs to another build of "
                       "the FMU", "comanip.call")], messages
    fmu.freeLibrary()


@pytest.mark.parametrize("kind", KINDS)
def test_the_fmu_state_restores_the_state_machines_state_and_reset_starts_over(request, kind):
    d = Driven(_fmus(request, kind)["ComanipController"])
    try:
        d.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=H)
        state = d.fmu.getFMUstate()
        d.fmu.terminate()
        with pytest.raises(FMICallException):
            d.fmu.doStep(currentCommunicationPoint=H, communicationStepSize=H)
        d.fmu.setFMUstate(state)  # back in stepComplete, after the first step
        d.fmu.doStep(currentCommunicationPoint=H, communicationStepSize=H)
        d.fmu.freeFMUstate(state)
        d.fmu.reset()  # back to instantiated: a new run
        d.initialise()
        d.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=H)
    finally:
        d.close()


def _declared_dependencies(fmu_path):
    """{output: set of the inputs its ``<Unknown>`` in ModelStructure/Outputs names}; every output has one."""
    with zipfile.ZipFile(fmu_path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    variables = root.findall("ModelVariables/ScalarVariable")
    by_index = {i + 1: v for i, v in enumerate(variables)}
    unknowns = root.findall("ModelStructure/Outputs/Unknown")
    outputs = [v.get("name") for v in variables if v.get("causality") == "output"]
    assert sorted(by_index[int(u.get("index"))].get("name") for u in unknowns) == sorted(outputs), fmu_path
    declared = {}
    for u in unknowns:
        # FMI 2.0 (2.2.8): without the attribute an output depends on *every* input (a host sees loops)
        assert u.get("dependencies") is not None, (fmu_path, u.attrib)
        on = [by_index[int(i)] for i in u.get("dependencies").split()]
        assert all(v.get("causality") == "input" for v in on), (fmu_path, u.attrib)
        kinds = (u.get("dependenciesKind") or "").split()
        assert len(kinds) == len(on) and set(kinds) <= {"dependent"}, (fmu_path, u.attrib)
        declared[by_index[int(u.get("index"))].get("name")] = {v.get("name") for v in on}
    return declared


def _measured_dependencies(fmu, vr, inputs, outputs, step=H, steps=3, nudge=1e-3):
    """{output: the inputs that move it within a step}: after ``steps`` steps, each input in turn set ``nudge``
    away and back, the outputs read in between (before the next fmi2DoStep).  Then a step: (measured, whether
    that step moved an output)."""
    for k in range(steps):
        fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
    out_vrs = [vr[n] for n in outputs]
    before = fmu.getReal(out_vrs)
    measured = {name: set() for name in outputs}
    for name in inputs:
        (value,) = fmu.getReal([vr[name]])
        fmu.setReal([vr[name]], [value + nudge])
        for output, was, now in zip(outputs, before, fmu.getReal(out_vrs)):
            if now != was:
                measured[output].add(name)
        fmu.setReal([vr[name]], [value])
    fmu.setReal([vr[n] for n in inputs], [v + nudge for v in fmu.getReal([vr[n] for n in inputs])])
    fmu.doStep(currentCommunicationPoint=steps * step, communicationStepSize=step)
    return measured, fmu.getReal(out_vrs) != before


# the pythonfmu FMUs through the shim's direct path and through pythonfmu; the native ones (no such switch)
DEPENDENCY_RUNS = [(name, direct, kind) for name in NATIVE_MODELS
                   for direct, kind in (("1", "pythonfmu"), ("0", "pythonfmu"), ("1", "native"))]


@pytest.mark.parametrize("name,direct,kind", DEPENDENCY_RUNS,
                         ids=[f"{n}-{'native' if k == 'native' else 'direct' if d == '1' else 'through pythonfmu'}"
                              for n, d, k in DEPENDENCY_RUNS])
def test_each_outputs_declared_dependencies_are_the_inputs_that_move_it_within_a_step(request, name, direct, kind,
                                                                                       monkeypatch):
    """Per output: the inputs its ``dependencies`` names are the inputs that change it when set between two
    steps.  For comanip's FMUs that is none (each output is computed in fmi2DoStep from the inputs set before
    it and only read afterwards), which the modelDescription must then say, not leave out."""
    monkeypatch.setenv("COMANIP_SHIM_DIRECT", direct)
    fmus = _fmus(request, kind)
    declared = _declared_dependencies(fmus[name])
    d = Driven(fmus[name])
    try:
        inputs = [v.name for v in d.md.modelVariables if v.causality == "input"]
        outputs = [v.name for v in d.md.modelVariables if v.causality == "output" and v.type == "Real"]
        assert inputs and sorted(outputs) == sorted(declared)
        measured, stepped = _measured_dependencies(d.fmu, d.vr, inputs, outputs)
    finally:
        d.close()
    assert measured == declared
    assert stepped  # and the step does take the inputs


def test_the_hil_bridges_declared_dependencies_are_the_inputs_that_move_its_outputs(fmus):
    from tests.target_process import TargetProcess

    declared = _declared_dependencies(fmus["ComanipBridge"])
    target = TargetProcess()
    try:
        md = read_model_description(str(fmus["ComanipBridge"]))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmus["ComanipBridge"])),
                        modelIdentifier="ComanipBridge", instanceName="bridge")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setString([vr["host"]], [target.host])
        fmu.setInteger([vr["port"]], [target.port])
        fmu.exitInitializationMode()
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        assert inputs and sorted(outputs) == sorted(declared)
        measured, stepped = _measured_dependencies(fmu, vr, inputs, outputs)
        fmu.terminate()
        fmu.freeInstance()
    finally:
        target.stop()
    assert measured == declared
    assert stepped


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("stop", [10.0, 5.0], ids=["10 s: a sliver of 9.97e-12 s", "5 s: 1.7e-8 h short"])
def test_the_controller_runs_on_a_host_grid_that_adds_up_h_and_clips_its_last_step(request, kind, stop):
    """OMSimulator's grid: t_k+1 = t_k + h added up, the last step clipped at the stop time.  Stop 10 s: 100,000
    steps reach 9.999999999990033, then a step of 9.97e-12 s (shorter than 2e-6 h: nothing to do, the outputs
    unchanged); stop 5 s: the last of 50,000 steps is 1.7e-8 h short of h (it ends on t_start + k h)."""
    times = oms_times(stop, H)
    d = Driven(_fmus(request, kind)["ComanipController"])
    try:
        for t, t_next in zip(times[:-2], times[1:-1]):
            d.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
        before = d.get(["tau1", "tau2"])
        d.set("dq1", 1e-3)  # a step that computes would see this (an acceleration of 10 rad/s^2)
        last = times[-1] - times[-2]
        d.fmu.doStep(currentCommunicationPoint=times[-2], communicationStepSize=last)  # fmpy raises on fmi2Error
        after = d.get(["tau1", "tau2"])
        assert (after == before) == (last < 2e-6 * H), (last, before, after)
        # and a step that ends off the grid is still refused
        with pytest.raises(FMICallException):
            d.fmu.doStep(currentCommunicationPoint=times[-1], communicationStepSize=H * (1 + 1e-5))
        assert any("is not a whole multiple" in text for _, s, text, _ in d.messages if s == 3), d.messages
    finally:
        d.close()
    assert not np.isnan(after).any()
