"""The FMI 3.0 co-simulation variants of ComanipPlant, ComanipHuman and ComanipController (issue 25).

Built with pythonfmu3 from the same scripts and support module as the FMI 2.0 FMUs
(``comanip build --fmi 3``).  Checked here through fmpy: ``fmpy validate`` finds nothing; the
FMI-facing layer (units, ranges, starts, fixedInternalStepSize, output dependencies) says what
the FMI 2.0 one says; ``fmpy simulate`` runs each FMU; a refused step is fmi3Error with the
message the FMI 2.0 FMU gives; and the paper scenario through comanip's master is the FMI 2.0
run bit for bit in both schemes.
"""

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from comanip.orchestrator.fmu_build import FMI3_MODELS, build_fmus, fmi_dir
from comanip.orchestrator.session import simulate
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from comanip import ssp
from tests.test_fmu_robustness import FOLDERS

pytest.importorskip("pythonfmu3", reason="the FMI 3.0 FMUs are built with pythonfmu3 (pip install pythonfmu3)")

H = 1e-4


@pytest.fixture(scope="module")
def fmus3():
    from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR

    return {name: path for name, (path, _) in build_fmus(DEFAULT_FMU_DIR, fmi=3).items()}


def _md_root(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_built_for_fmi3_beside_fmi2(fmus3, fmus):
    assert set(fmus3) == set(FMI3_MODELS)
    for name, path in fmus3.items():
        assert path.parent == fmi_dir(fmus[name].parent, 3)
        assert read_model_description(str(path)).fmiVersion == "3.0"
        assert read_model_description(str(fmus[name])).fmiVersion == "2.0"


@pytest.mark.parametrize("name", FMI3_MODELS)
def test_fmpy_validate_is_clean(fmus3, name):
    assert validate_fmu(str(fmus3[name])) == []


@pytest.mark.parametrize("name", FMI3_MODELS)
def test_same_face_as_fmi2(fmus3, fmus, name):
    """Every FMI 2.0 variable is there with the same value reference, causality, unit, start, min, max and
    description; FMI 3.0 adds only its independent variable ``time`` [s], declared last."""
    two = {v.name: v for v in read_model_description(str(fmus[name])).modelVariables}
    three = {v.name: v for v in read_model_description(str(fmus3[name])).modelVariables}
    assert set(three) == set(two) | {"time"}
    assert three["time"].causality == "independent" and three["time"].unit == "s"
    assert three["time"].valueReference == len(two)
    kinds = {"Float64": "Real", "Int32": "Integer"}
    for n, v2 in two.items():
        v3 = three[n]
        assert kinds[v3.type] == v2.type, n
        for attr in ("valueReference", "causality", "variability", "unit", "description", "min", "max"):
            assert getattr(v3, attr) == getattr(v2, attr), (n, attr)
        assert (v3.start is None) == (v2.start is None), n
        if v2.start is not None:
            assert float(v3.start) == float(v2.start), n  # the same double (repr), not 16 digits


@pytest.mark.parametrize("name", FMI3_MODELS)
def test_outputs_declare_no_input_dependencies(fmus3, name):
    """Every output is computed in doStep: an empty ``dependencies`` (FMI 3.0 2.4.8: none), as in FMI 2.0."""
    outputs = _md_root(fmus3[name]).findall("ModelStructure/Output")
    assert outputs
    for out in outputs:
        assert out.get("dependencies") == ""


def test_fixed_internal_step_is_h(fmus3):
    """The controller samples at h: fixedInternalStepSize = h and no variable communication step; the plant and
    the human compute over any step (no fixed internal step is declared for them)."""
    cs = _md_root(fmus3["ComanipController"]).find("CoSimulation")
    assert float(cs.get("fixedInternalStepSize")) == H
    assert cs.get("canHandleVariableCommunicationStepSize") == "false"
    for name in ("ComanipPlant", "ComanipHuman"):
        cs = _md_root(fmus3[name]).find("CoSimulation")
        assert cs.get("fixedInternalStepSize") is None
        assert cs.get("canHandleVariableCommunicationStepSize") == "true"


@pytest.mark.parametrize("name", FMI3_MODELS)
def test_fmpy_simulate_runs_each(fmus3, fmus, name):
    """fmpy's FMI 3.0 simulate on each FMU alone equals its FMI 2.0 twin's run bit for bit (50 ms, h)."""
    three = simulate_fmu(str(fmus3[name]), stop_time=0.05, output_interval=H)
    two = simulate_fmu(str(fmus[name]), stop_time=0.05, output_interval=H)
    assert len(three) == len(two) == 501
    for column in two.dtype.names:
        assert np.array_equal(three[column], two[column]), column
    assert np.isfinite(three["time"]).all()


def _instance(path, tmp_path, messages):
    from fmpy import extract

    md = read_model_description(str(path))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(tmp_path / "x")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="C3")
    fmu.instantiate(logMessage=lambda env, status, category, text: messages.append((status, category, text)))
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def test_refused_step_is_fmi3_error_with_the_message(fmus3, tmp_path):
    """A communication step that is not a whole number of h is refused as in FMI 2.0: fmi3Error, the step rule's
    message under comanip.step; the FMU's time stays where it was."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import fmi3Error

    messages = []
    fmu, vr = _instance(fmus3["ComanipController"], tmp_path, messages)
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmu.doStep(0.0, H)
        with pytest.raises(FMICallException) as refused:
            fmu.doStep(H, 1.5 * H)
        assert refused.value.status == fmi3Error
        status, category, text = messages[-1]
        assert (status, category) == (fmi3Error, b"comanip.step")
        assert b"not a whole multiple of the FMU's fixed step" in text
        assert fmu.getFloat64([vr["time"]]) == [H]
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_refusal_messages_name_fmi3_calls(fmus3, tmp_path):
    """A doStep before initialisation is refused naming FMI 3.0's calls (the same rule as FMI 2.0's)."""
    from fmpy.fmi1 import FMICallException

    messages = []
    fmu, _ = _instance(fmus3["ComanipPlant"], tmp_path, messages)
    try:
        with pytest.raises(FMICallException):
            fmu.doStep(0.0, H)
        assert b"fmi3DoStep before initialisation (fmi3ExitInitializationMode)" in messages[-1][2]
    finally:
        fmu.freeInstance()


@pytest.mark.parametrize("name", ["ComanipPlant", "ComanipController"])
def test_unknown_or_mistyped_value_references_are_fmi3_error_naming_them(fmus3, tmp_path, name):
    """As in FMI 2.0 (issue 23, defect 7): fmi3Error and a message naming the value reference, never pythonfmu3's
    fmi3Fatal; the instance stays usable."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import fmi3Error

    messages = []
    fmu, vr = _instance(fmus3[name], tmp_path, messages)
    real = next(n for n in ("tau1", "x") if n in vr)
    try:
        calls = [(fmu.getFloat64, [99999], b"fmi3GetFloat64: no variable has valueReference 99999"),
                 (fmu.getInt32, [99999], b"fmi3GetInt32: no variable has valueReference 99999"),
                 (fmu.getBoolean, [2**32 - 1], b"no variable has valueReference 4294967295"),
                 (fmu.getString, [99999], b"fmi3GetString: no variable has valueReference 99999"),
                 (lambda refs: fmu.setFloat64(refs, [1.0]), [99999],
                  b"fmi3SetFloat64: no variable has valueReference 99999; nothing was set"),
                 (lambda refs: fmu.setInt32(refs, [1]), [2**32 - 1], b"no variable has valueReference 4294967295"),
                 (fmu.getInt32, [vr[real]], f"fmi3GetInt32: valueReference {vr[real]} ({real}) is not a "
                                            "Int32".encode())]
        for call, refs, words in calls:
            with pytest.raises(FMICallException) as refused:
                call(refs)
            assert refused.value.status == fmi3Error, words
            assert words in messages[-1][2] and messages[-1][1] == b"comanip.call", messages[-1]
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmu.doStep(0.0, H)  # still usable
        assert len(fmu.getFloat64([vr[real]])) == 1
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_refused_set_is_fmi3_error_through_the_shim(fmus3, tmp_path):
    """pythonfmu3 answers fmi3OK for a call in which the slave logged an error; comanip's FMI 3.0 shim makes it
    fmi3Error: setting an output, and a fixed parameter after initialisation, are refused and change nothing."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import fmi3Error

    messages = []
    fmu, vr = _instance(fmus3["ComanipController"], tmp_path, messages)
    try:
        with pytest.raises(FMICallException) as refused:
            fmu.setFloat64([vr["tau1"]], [1.0])
        assert refused.value.status == fmi3Error
        assert b"fmi3SetFloat64: tau1 has causality output" in messages[-1][2]
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        with pytest.raises(FMICallException):
            fmu.setFloat64([vr["T0"]], [0.004])
        assert b"T0 is a fixed parameter" in messages[-1][2]
        assert fmu.getFloat64([vr["T0"], vr["tau1"]]) == [0.005, 0.0]
        with pytest.raises(FMICallException):
            fmu.setInt32([vr["mode"]], [0])
        assert b"fmi3SetInt32: mode is a fixed parameter" in messages[-1][2]
    finally:
        fmu.terminate()
        fmu.freeInstance()


def test_a_bad_parameter_fails_initialisation_with_fmi3_error(fmus3, tmp_path):
    """A parameter the model refuses (T0 > T) makes fmi3ExitInitializationMode fmi3Error, the rule's message under
    comanip.parameter (plant.parameters: the same check as FMI 2.0)."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import fmi3Error

    messages = []
    fmu, vr = _instance(fmus3["ComanipController"], tmp_path, messages)
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.setFloat64([vr["T0"]], [0.02])
        with pytest.raises(FMICallException) as refused:
            fmu.exitInitializationMode()
        assert refused.value.status == fmi3Error
        assert messages[-1][1] == b"comanip.parameter" and b"T0" in messages[-1][2]
    finally:
        fmu.freeInstance()


@pytest.mark.parametrize("name", FMI3_MODELS)
def test_start_time_reaches_the_model(fmus3, fmus, name):
    """fmi3EnterInitializationMode's startTime is the model's t_start (pythonfmu3 drops it; the shim hands it
    on): a run from t = 0.75 s equals the FMI 2.0 FMU's run from there bit for bit."""
    three = simulate_fmu(str(fmus3[name]), start_time=0.75, stop_time=0.77, output_interval=H)
    two = simulate_fmu(str(fmus[name]), start_time=0.75, stop_time=0.77, output_interval=H)
    assert len(three) == len(two) == 201
    for column in two.dtype.names:
        assert np.array_equal(three[column], two[column]), column


@pytest.fixture(scope="module")
def system3(fmus3, tmp_path_factory):
    """comanip's SSD and parameter sets in a folder of their own, its components the FMI 3.0 FMUs."""
    folder = tmp_path_factory.mktemp("system_fmi3")
    for f in Path(ssp.__file__).parent.glob("*.ss[dv]"):
        shutil.copy(f, folder)
    (folder / "resources").mkdir()
    for path in fmus3.values():
        shutil.copy(path, folder / "resources" / path.name)
    return folder / "comanip.ssd"


@pytest.fixture(scope="module")
def mixed_system(fmus3, fmus, tmp_path_factory):
    """comanip's SSD with the FMI 3.0 controller and the FMI 2.0 plant and human, in one process."""
    folder = tmp_path_factory.mktemp("system_mixed")
    for f in Path(ssp.__file__).parent.glob("*.ss[dv]"):
        shutil.copy(f, folder)
    (folder / "resources").mkdir()
    for name in ("ComanipPlant", "ComanipHuman"):
        shutil.copy(fmus[name], folder / "resources" / fmus[name].name)
    shutil.copy(fmus3["ComanipController"], folder / "resources" / "ComanipController.fmu")
    return folder / "comanip.ssd"


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_mixed_fmi2_and_fmi3_components_equal_fmi2(mixed_system, scheme):
    two = simulate(None, mode="es", stop_time=0.05, scheme=scheme).results["es"]
    mixed = simulate(str(mixed_system), mode="es", stop_time=0.05, scheme=scheme).results["es"]
    assert np.array_equal(two.data, mixed.data)


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_paper_scenario_equals_fmi2_bit_for_bit(system3, fmus, scheme):
    """The paper scenario (both modes, 0.2 s) through comanip's master: FMI 3.0 components give the FMI 2.0 run's
    every number, bit for bit."""
    two = simulate(None, mode="both", stop_time=0.2, scheme=scheme)
    three = simulate(str(system3), mode="both", stop_time=0.2, scheme=scheme)
    for mode in ("es", "baseline"):
        a, b = two.results[mode], three.results[mode]
        assert a.names == b.names
        assert a.data.shape == b.data.shape == (2001, len(a.names))
        assert np.array_equal(a.data, b.data), mode
    assert np.ptp(two.results["es"].data[:, 1:], axis=0).max() > 0  # it moved: not two runs of nothing


def test_repository_system_names_fmi3_components(fmus3, tmp_path):
    """comanip's own SSD may name the FMI 3.0 builds as resources/fmi3/<name>.fmu (found, built if missing)."""
    from comanip.orchestrator.fmu_build import find_fmu

    for name, path in fmus3.items():
        assert find_fmu(Path(ssp.__file__).parent, f"resources/fmi3/{name}.fmu") == path
    assert find_fmu(Path(ssp.__file__).parent, "resources/fmi3/ComanipBridge.fmu") is None  # FMI 2.0 only


def test_scheduled_execution_is_refused_not_a_crash(fmus3, tmp_path):
    """PythonFMU3 0.3.4 has no Scheduled Execution (its fmi3InstantiateScheduledExecution throws a C++ exception
    out of an extern "C" function, which ends the host): the shim answers NULL with a message instead."""
    from fmpy import extract
    from fmpy.fmi3 import FMU3ScheduledExecution

    path = fmus3["ComanipController"]
    md = read_model_description(str(path))
    messages = []
    fmu = FMU3ScheduledExecution(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(tmp_path / "x")),
                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName="SE")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=lambda env, status, category, text: messages.append(text))
    assert messages and b"co-simulation only (no Scheduled Execution)" in messages[-1]



def test_ssp_pack_and_validate_take_fmi3_components(system3, tmp_path):
    """`comanip ssp pack`/`validate` of an SSD naming the FMI 3.0 FMUs: an SSP Real connector is an FMI 3.0
    Float64, an Integer an Int32; the packed archive is valid and runs like the folder."""
    from comanip.orchestrator.system.archive import pack, validate

    assert validate(system3) == []
    archive = pack(tmp_path / "comanip3.ssp", ssd=system3)
    assert validate(archive) == []
    with zipfile.ZipFile(archive) as z:
        with z.open("resources/ComanipController.fmu") as fmu, zipfile.ZipFile(fmu) as inner:
            assert b'fmiVersion="3.0"' in inner.read("modelDescription.xml")
    packed = simulate(str(archive), mode="es", stop_time=0.01).results["es"]
    folder = simulate(str(system3), mode="es", stop_time=0.01).results["es"]
    assert np.array_equal(packed.data, folder.data)


@pytest.mark.parametrize("name", FMI3_MODELS)
def test_fmu_state_saved_and_restored(fmus3, tmp_path, name):
    """canGetAndSetFMUState="true" is truthful: 10 steps from a saved state give the same outputs and time again."""
    from fmpy import extract

    path = fmus3[name]
    md = read_model_description(str(path))
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    time_vr = next(v.valueReference for v in md.modelVariables if v.name == "time")
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(tmp_path / "x")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="S")
    fmu.instantiate()
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        for k in range(10):
            fmu.doStep(k * H, H)
        state = fmu.getFMUState()
        for k in range(10, 20):
            fmu.doStep(k * H, H)
        first = fmu.getFloat64(outputs + [time_vr])
        fmu.setFMUState(state)
        assert fmu.getFloat64([time_vr]) == [10 * H]
        for k in range(10, 20):
            fmu.doStep(k * H, H)
        assert fmu.getFloat64(outputs + [time_vr]) == first
        fmu.freeFMUState(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()


PATH_CHILD3 = r"""
import os, sys
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave
folder, fmus = os.fsencode(sys.argv[1]), sys.argv[2:]
for fmu in fmus:
    md = read_model_description(fmu)
    name = md.coSimulation.modelIdentifier
    d = extract(fmu, unzipdir=os.fsdecode(os.path.join(folder, os.fsencode(name))))
    s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=name, instanceName="i")
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    for k in range(3):
        s.doStep(currentCommunicationPoint=k * 1e-4, communicationStepSize=1e-4)  # raises on fmi3Error
    s.terminate()
    s.freeInstance()
    print("ok", name, flush=True)
"""


# fmpy's FMI 3.0 instantiate encodes the resource path as UTF-8: it cannot pass a folder name that is not
FOLDERS3 = [f for f in FOLDERS if f.encode("utf-8", "replace").decode("utf-8") == f]


@pytest.mark.parametrize("folder", FOLDERS3, ids=[repr(f) for f in FOLDERS3])
def test_every_fmi3_fmu_runs_unpacked_under_any_folder_name(fmus3, tmp_path, folder):
    """As the FMI 2.0 FMUs (tests/test_fmu_robustness.py): pythonfmu3 makes every "%20" a space (it found no
    class and the host waited), and cannot take a path that is not UTF-8; the FMI 3.0 shim hands it such a
    folder as /proc/self/fd/<n> (folder_alias.c)."""
    where = os.path.join(os.fsencode(tmp_path), os.fsencode(folder))
    os.makedirs(where)
    names = sorted(fmus3)
    proc = subprocess.run([sys.executable, "-c", PATH_CHILD3, where, *(str(fmus3[n]) for n in names)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{proc.stdout}\n{proc.stderr[-3000:]}"
    assert proc.stdout.split() == [w for n in names for w in ("ok", n)]
