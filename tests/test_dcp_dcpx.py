"""The DCP slave description (hil_link.dcp.dcpx): read, write, semantic checks.

Checks against DCP's XSD need the schema from the DCPLib snapshot: they are in test_dcp_interop.py.
"""

import dataclasses

import pytest
from comanip.hil_link.dcp import dcpx
from comanip.hil_link.dcp.constants import DataType

from tests.dcp_support import dummy_description

# a description in the style of DCPLib's structural-parameter example, written for this test
STRUCTURED = """\ufeff<?xml version="1.0" encoding="UTF-8"?>
<dcpSlaveDescription dcpMajorVersion="1" dcpMinorVersion="0" dcpSlaveName="vec"
    uuid="0f0e0d0c-0b0a-4908-8706-050403020100">
  <OpMode><SoftRealTime/><NonRealTime defaultSteps="2" fixedSteps="false" minSteps="1" maxSteps="4"/></OpMode>
  <TimeRes><Resolution denominator="100"/>
    <ResolutionRange numeratorFrom="1" numeratorTo="10" denominator="1000"/></TimeRes>
  <Heartbeat><MaximumPeriodicInterval numerator="3" denominator="2"/></Heartbeat>
  <TransportProtocols>
    <UDP_IPv4 maxPduSize="1020">
      <Control host="127.0.0.1" port="8080"/>
      <DAT_input_output host="">
        <AvailablePortRange from="2048" to="65535"/><AvailablePort port="1500"/></DAT_input_output>
      <DAT_parameter><AvailablePort port="1501"/></DAT_parameter>
    </UDP_IPv4>
  </TransportProtocols>
  <CapabilityFlags canAcceptConfigPdus="true" canHandleVariableSteps="1"/>
  <Variables>
    <Variable name="y" valueReference="1"><Output defaultSteps="2" fixedSteps="false" minSteps="1" maxSteps="8">
      <Float64 unit="N"/><Dimensions><Dimension linkedVR="3"/></Dimensions></Output></Variable>
    <Variable name="a" valueReference="2" variability="discrete"><Input><Float64 start="0.1 -0.0 INF"/>
      <Dimensions><Dimension linkedVR="3"/></Dimensions></Input></Variable>
    <Variable name="dim" valueReference="3" variability="fixed">
      <StructuralParameter><Uint16 start="3"/></StructuralParameter></Variable>
    <Variable name="label" valueReference="4"><Parameter><String start="hello world"/></Parameter></Variable>
    <Variable name="blob" valueReference="5"><Input><Binary start="00FF10"/></Input></Variable>
  </Variables>
  <Log><Categories><Category id="1" name="SIM"/></Categories>
    <Templates><Template id="1" category="1" level="3" msg="%float64"/></Templates></Log>
</dcpSlaveDescription>
"""


def test_read_a_description_with_dimensions_ranges_and_every_kind_of_variable():
    d = dcpx.read(STRUCTURED.encode())
    assert (d.name, d.uuid, d.major, d.minor) == ("vec", "0f0e0d0c-0b0a-4908-8706-050403020100", 1, 0)
    assert d.soft_real_time and not d.hard_real_time
    assert d.non_real_time == dcpx.NonRealTime(2, False, 1, 4)
    assert d.resolutions == [dcpx.Resolution(1, 100, True, None)]
    assert d.default_resolution() == (1, 100)
    assert d.supports_resolution(2, 200) and d.supports_resolution(7, 1000) and not d.supports_resolution(1, 3)
    assert d.heartbeat == (3, 2)
    assert (d.control_host, d.control_port, d.max_pdu_size) == ("127.0.0.1", 8080, 1020)
    assert 2048 in d.io_ports and 1500 in d.io_ports and 2000 not in d.io_ports and 1501 in d.param_ports
    y, a, dim, label, blob = d.variables
    assert (y.causality, y.data_type, y.type_attributes, y.default_steps, y.fixed_steps) == \
        ("Output", DataType.float64, {"unit": "N"}, 2, False)
    assert a.start[0] == 0.1 and str(a.start[1]) == "-0.0" and a.start[2] == float("inf")
    assert a.dimensions == (("linkedVR", 3),) and d.dimensions(a) == (3,) and d.dimensions(a, {3: 5}) == (5,)
    assert a.attributes == {"variability": "discrete"}
    assert dim.causality == "StructuralParameter" and dim.start == (3,)
    assert label.start == ("hello world",) and blob.start == (b"\x00\xff\x10",)
    assert d.log_categories == {1: "SIM"} and d.log_templates == [(1, 1, 3, "%float64")]


def test_write_then_read_gives_the_same_description_bit_for_bit():
    d = dcpx.read(STRUCTURED.encode())
    again = dcpx.read(dcpx.to_xml(d))
    assert again == d
    desc = dummy_description(port=4711)
    desc.variables[0].start = (0.1 + 0.2,)  # 0.30000000000000004 must survive
    back = dcpx.read(dcpx.to_xml(desc))
    assert back == desc and back.variables[0].start[0] == 0.1 + 0.2


def test_write_keeps_the_schema_order_and_what_it_does_not_interpret(tmp_path):
    text = STRUCTURED.replace("<TimeRes>", "<UnitDefinitions><Unit name=\"N\"/></UnitDefinitions><TimeRes>")
    d = dcpx.read(text.encode())
    path = dcpx.write(d, tmp_path / "x.dcpx")
    xml = path.read_text()
    order = [xml.index(f"<{tag}") for tag in ("OpMode", "UnitDefinitions", "TimeRes", "Heartbeat", "TransportProtocols",
                                            "CapabilityFlags", "Variables", "Log")]
    assert order == sorted(order)
    assert '<Unit name="N" />' in xml


def _problems(**changes):
    d = dummy_description(port=1)
    for k, v in changes.items():
        setattr(d, k, v)
    return dcpx.check(d)


def test_the_dummy_description_passes_the_checks():
    assert dcpx.check(dummy_description(port=1)) == []


@pytest.mark.parametrize("change, words", [
    (dict(uuid="not-a-uuid"), "is not a UUID"),
    (dict(name=""), "dcpSlaveName is empty"),
    (dict(soft_real_time=False, non_real_time=None), "no operating mode"),
    (dict(resolutions=[]), "no Resolution"),
    (dict(resolutions=[dcpx.Resolution(0, 10)]), "must be >= 1"),
    (dict(udp=False), "no UDP_IPv4"),
    (dict(control_port=None), "no Control port"),
    (dict(io_ports=dcpx.PortSet(ranges=[(5000, 4000)])), "AvailablePortRange 5000..4000"),
    (dict(non_real_time=dcpx.NonRealTime(1, False)), "minSteps <= maxSteps"),
])
def test_semantic_checks(change, words):
    assert any(words in p for p in _problems(**change)), _problems(**change)


def test_variable_checks():
    d = dummy_description(port=1)
    u, n, y, m, t = d.variables
    d.variables = [u, dataclasses.replace(n, name="u"), dataclasses.replace(y, value_reference=10),
                   dataclasses.replace(m, causality="Input"), dataclasses.replace(t, start=(1.0, 2.0)),
                   dcpx.Variable("s", 30, "StructuralParameter", DataType.float64, (1.0,)),
                   dcpx.Variable("v", 31, "Input", DataType.float64, (0.0,), dimensions=(("linkedVR", 10),)),
                   dcpx.Variable("w", 32, "Input", DataType.int8, (300,))]
    text = " | ".join(dcpx.check(d))
    for words in ("'u': the name is used twice", "value reference 10 is used twice", "'m': an Input needs a start",
                  "'t': 2 start values for 1 elements", "'s': a structural parameter must be Uint8..Uint64",
                  "'v': dimension linked to value reference 10, which is not a structural parameter",
                  "'w': start value 300 is not a int8"):
        assert words in text


def test_read_errors_name_the_file(tmp_path):
    with pytest.raises(dcpx.DcpxError, match="missing.dcpx: cannot read"):
        dcpx.read(tmp_path / "missing.dcpx")
    bad = tmp_path / "bad.dcpx"
    bad.write_text("<dcpSlaveDescription")
    with pytest.raises(dcpx.DcpxError, match="bad.dcpx: not well-formed XML"):
        dcpx.read(bad)
    bad.write_bytes(dcpx.to_xml(dummy_description(port=1)).replace(b'uuid="4f1c', b'uuid="xx1c'))
    with pytest.raises(dcpx.DcpxError, match="bad.dcpx: uuid 'xx1c"):
        dcpx.read(bad)
    assert dcpx.read(bad, checked=False).uuid.startswith("xx1c")
    bad.write_text('<fmiModelDescription fmiVersion="2.0"/>')
    with pytest.raises(dcpx.DcpxError, match="not dcpSlaveDescription"):
        dcpx.read(bad)
