"""docs/dcp-profile.md against the code: the PDU table, the field layouts, the states, the test vectors."""

import re
import struct
from pathlib import Path

import pytest
from comanip.hil_link.dcp import pdu as P
from comanip.hil_link.dcp.constants import PduType, State

DOC = Path(__file__).resolve().parent.parent / "docs" / "dcp-profile.md"
SIZES = {"u8": "B", "u16": "H", "u32": "I", "u64": "Q", "i64": "q", "u8[16]": "16s"}


def _section(number):
    text = DOC.read_text()
    return re.search(rf"\n## {number}\. .*?(?=\n## |\Z)", text, re.S).group(0)


def test_pdu_table_matches_the_codec():
    rows = re.findall(r"^\| 0x([0-9A-F]{2}) \| (\w+) \| (master|slave|both) \| (\d+\+?) \|$", _section(2), re.M)
    assert [r[1] for r in rows] == [t.name for t in PduType]
    for tid, name, sender, size in rows:
        t = PduType[name]
        assert int(tid, 16) == t
        assert size == f"{P.MIN_SIZES[t]}{'+' if P.LAYOUTS[t][2] else ''}", name
        assert sender == ("master" if t < 0x90 else "slave" if t < 0xF0 else "both"), name


def test_states_are_listed_with_their_ids():
    text = _section(2).split("States (`state_id`):")[1].split("Op modes")[0]
    listed = dict(re.findall(r"(\w+) 0x([0-9A-F]{2})[,.]", text))
    assert {name: int(v, 16) for name, v in listed.items()} == {s.name: int(s) for s in State}


def test_field_table_matches_the_layouts():
    rows = re.findall(r"^\| ([A-Z][\w, ]+) \| ([^|]+) \|$", _section(3), re.M)
    seen = set()
    for names, fields in rows:
        if names == "PDU":
            continue
        want_fields = [] if fields.strip() == "(none)" else [f.strip().split(" ") for f in fields.split(",")]
        for name in (n.strip() for n in names.split(",")):
            fmt, field_names, tail = P.LAYOUTS[PduType[name]]
            header = 1 if 0xE0 <= PduType[name] < 0xF0 else 2  # header fields after type_id (NTF: sender only)
            body_names = field_names[header:] + ((tail,) if tail else ())
            assert [f[0] for f in want_fields] == list(body_names), name
            body_fmt = re.findall(r"\d*[A-Za-z]", fmt[1:])[header:]
            doc_fmt = [SIZES[kind] for _, kind in want_fields if kind != "bytes"]
            assert body_fmt == doc_fmt, name
            seen.add(name)
    assert seen == {t.name for t in PduType}


def _vectors():
    rows = re.findall(r"^\| (\w+) \| ([^|]+) \| `([0-9a-f ]+)` \|$", _section(10), re.M)
    assert len(rows) == 12
    return rows


@pytest.mark.parametrize("name, fields, hexes", _vectors(), ids=lambda x: x if isinstance(x, str) and "=" not in x
                         and " " not in x else None)
def test_the_documents_test_vectors(name, fields, hexes):
    cls = P.PDU_CLASSES[PduType[name]]
    values = {}
    for item in fields.split(","):
        key, value = (s.strip() for s in item.split("="))
        if key == "slave_uuid":
            values[key] = P.uuid_bytes(value)
        elif key in ("payload", "configuration", "log_entries", "log_arguments"):
            values[key] = bytes.fromhex(value)
        else:
            values[key] = int(value, 0)
    pdu = cls(**values)
    data = bytes.fromhex(hexes.replace(" ", ""))
    assert P.encode(pdu) == data
    assert P.decode(data) == pdu


def test_the_dat_vector_is_dcplibs_sin_10():
    import math

    assert struct.pack("<d", math.sin(10)).hex() == "524ff3f59e68e1bf"


# ---------------------------------------------------------------------------- section 12: comanip's controller slave


def _controller_description():
    from comanip.controller.interface import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
    from comanip.hil_link import comanip_dcp as cd

    return cd.controller_description(CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, 1e-4)


def test_the_controller_slaves_variable_table_is_its_description():
    desc = _controller_description()
    cells = r"\|\s*([^|]*?)\s*"
    rows = re.findall(rf"^\| (\w+) \| (\d+) \| (Input|Output|Parameter) {cells * 4}\|$", _section(12), re.M)
    want = []
    for v in desc.variables:
        attrs = v.type_attributes
        rng = f"{attrs['min']}–{attrs['max']}" if "min" in attrs else ""
        start = "" if v.start is None else repr(v.start[0])
        want.append((v.name, str(v.value_reference), v.causality, v.data_type.xml, attrs.get("unit", ""), start, rng))
    assert rows == want
    assert f"UUID `{desc.uuid}`" in _section(12) and f"dcpSlaveName `{desc.name}`" in _section(12)


def test_the_controller_slaves_test_vectors():
    import math

    from comanip.controller import EstimateScaleController
    from comanip.controller.parameters import controller_params

    rows = re.findall(r"^\| (\w+) \| ([^|]+) \| `([0-9a-f ]+)` \|$", _section(12), re.M)
    assert [r[0] for r in rows] == ["CFG_parameter"] * 2 + ["DAT_input_output"] * 4
    core = EstimateScaleController(controller_params({"delay_steps": 0}), t_start=0.0)
    samples = [(math.pi / 6, 2 * math.pi / 3, 0.0, 0.0, 0.0),  # (q1, q2, dq1, dq2, t) of steps 0 and 1
               (math.pi / 6 + 1e-7, 2 * math.pi / 3, 0.001, -0.002, 1e-4)]
    outputs = [core.step(s[4], *s[:4]) for s in samples]
    for name, fields, hexes in rows:
        data = bytes.fromhex(hexes.replace(" ", ""))
        pdu = P.decode(data)
        assert pdu.type_id == PduType[name] and P.encode(pdu) == data
        if name == "CFG_parameter":
            values = dict(item.strip().split("=") for item in fields.split(","))
            assert pdu == P.CFG_parameter(*(int(values[k], 0) for k in ("pdu_seq_id", "receiver", "parameter_vr",
                                                                         "source_data_type")),
                                          bytes.fromhex(values["configuration"]))
            continue
        step = pdu.pdu_seq_id
        assert f"pdu_seq_id={step}, data_id={pdu.data_id} " in fields
        want = samples[step] if pdu.data_id == 1 else outputs[step]
        assert pdu.payload == struct.pack(f"<{len(want)}d", *want)
