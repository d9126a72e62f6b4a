"""fmpy's SSP reader (fmpy.ssp.ssd.read_ssd) on our system description.

fmpy reads SSDs only from .ssp archives (a zip with SystemStructure.ssd at the
root) and validates them against the SSP 1.0 schema.  Two inputs: the
repository's ssp/comanip.ssd zipped as it is with the SSV files beside it (its
binding says source="paper.ssv"), and the archive ``pack`` writes (binding
source="resources/paper.ssv").  Components, connectors, connections and the
bound parameter set must come out as our own reader (orchestrator.system.ssd) and the
FMUs' model descriptions say.  (fmpy's simulate_ssp ignores parameter bindings;
it is not used here.)
"""

import zipfile

import pytest
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.system.ssd import read_ssd
from comanip.orchestrator.system.ssv import read_ssv
from fmpy import read_model_description
from fmpy.ssp.ssd import read_ssd as fmpy_read_ssd

from tests.native.hosts_common import make_archive

KIND_OF_CAUSALITY = {"input": "input", "output": "output", "parameter": "parameter"}


@pytest.fixture(scope="module")
def ours():
    return read_ssd(SSP_DIR / "comanip.ssd")


@pytest.fixture(scope="module", params=["repository-ssd", "packed-archive"])
def read(request, fmus, tmp_path_factory):
    """(fmpy's SystemStructureDescription, the binding source the SSD must name)."""
    tmp = tmp_path_factory.mktemp(request.param)
    if request.param == "repository-ssd":
        path = tmp / "repository.ssp"
        with zipfile.ZipFile(path, "w") as z:
            z.write(SSP_DIR / "comanip.ssd", "SystemStructure.ssd")
            for ssv in SSP_DIR.glob("*.ssv"):
                z.write(ssv, ssv.name)
        source = "paper.ssv"
    else:
        path = make_archive(tmp / "comanip.ssp", fmus)
        source = "resources/paper.ssv"
    return fmpy_read_ssd(str(path), validate=True), source


def test_system_and_components(read, ours):
    ssd, _ = read
    assert ssd.version == "1.0" and ssd.name == "comanip"
    system = ssd.system
    assert system.name == ours.name == "comanip"
    comps = {e.name: e for e in system.elements}
    assert list(comps) == ["Plant", "Human", "Controller"] == list(ours.components)
    for name, comp in comps.items():
        assert comp.type == "application/x-fmu-sharedlibrary" == ours.components[name].type
        assert comp.source == f"resources/Comanip{name}.fmu" == ours.components[name].source
        assert [(c.name, c.kind) for c in comp.connectors] == \
            [(c.name, c.kind) for c in ours.components[name].connectors.values()]


def test_connectors_are_the_fmus_variables(read, fmus):
    """Every connector is an FMU variable of the same causality, and every input/output/parameter has one."""
    ssd, _ = read
    for comp in ssd.system.elements:
        md = read_model_description(str(fmus[f"Comanip{comp.name}"]))
        variables = {v.name: KIND_OF_CAUSALITY[v.causality] for v in md.modelVariables
                     if v.causality in KIND_OF_CAUSALITY}
        assert {c.name: c.kind for c in comp.connectors} == variables, comp.name


def test_connections(read, ours):
    ssd, _ = read
    got = [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections]
    want = [(c.start_element, c.start_connector, c.end_element, c.end_connector) for c in ours.connections]
    assert got == want
    assert len(got) == 10
    assert set(got) == {
        ("Plant", "x", "Human", "x"), ("Plant", "y", "Human", "y"),
        ("Plant", "q1", "Controller", "q1"), ("Plant", "q2", "Controller", "q2"),
        ("Plant", "dq1", "Controller", "dq1"), ("Plant", "dq2", "Controller", "dq2"),
        ("Human", "F_H_x", "Plant", "F_H_x"), ("Human", "F_H_y", "Plant", "F_H_y"),
        ("Controller", "tau1", "Plant", "tau1"), ("Controller", "tau2", "Plant", "tau2"),
    }



def test_parameter_binding_and_values(read):
    ssd, source = read
    bindings = ssd.system.parameterBindings
    assert [b.source for b in bindings] == [source]
    assert all(not e.parameterBindings for e in ssd.system.elements)  # bound at system level only
    (pset,) = bindings[0].parameterValues
    assert pset.name == "paper"
    want = read_ssv(SSP_DIR / "paper.ssv")
    got = {p.name: p for p in pset.parameters}
    assert set(got) == set(want)
    for name, value in want.items():
        assert got[name].type == ("Integer" if isinstance(value, int) else "Real"), name
        assert float(got[name].value) == float(value), name


def test_units(read, ours):
    ssd, _ = read
    got = {u.name for u in ssd.units}
    assert got == set(ours.units)
    newton = next(u for u in ssd.units if u.name == "N")
    assert (newton.kg, newton.m, newton.s) == (1, 1, -2)
