"""DCP PDUs and payloads (hil_link.dcp.pdu, .values): layouts, round trips, validated decoding."""

import math
import struct

import pytest
from comanip.hil_link.dcp import pdu as P
from comanip.hil_link.dcp.constants import MAX_PDU, DataType, Error, PduType, State
from comanip.hil_link.dcp.values import PayloadCodec, cast_allowed, check_value

# the sizes DCPLib's PDU classes check (SIZE_HANDLING / isSizeCorrect), "+" = at least
DCPLIB_SIZES = {
    "STC_register": 24, "STC_deregister": 5, "STC_prepare": 5, "STC_configure": 5, "STC_initialize": 5, "STC_run": 13,
    "STC_do_step": 9, "STC_send_outputs": 5, "STC_stop": 5, "STC_reset": 5, "CFG_time_res": 12, "CFG_steps": 10,
    "CFG_input": 17, "CFG_output": 16, "CFG_clear": 4, "CFG_target_network_information": 13,
    "CFG_source_network_information": 13, "CFG_parameter": "13+", "CFG_tunable_parameter": 17,
    "CFG_param_network_information": 13, "CFG_logging": 7, "CFG_scope": 7, "INF_state": 4, "INF_error": 4,
    "INF_log": 6, "RSP_ack": 4, "RSP_nack": 8, "RSP_state_ack": 5, "RSP_error_ack": 6, "RSP_log_ack": "4+",
    "NTF_state_changed": 3, "NTF_log": "11+", "DAT_input_output": "5+", "DAT_parameter": "5+",
}


def _sample(cls):
    values = []
    for name in cls._fields:
        if name == "slave_uuid":
            values.append(P.uuid_bytes("b5279485-720d-4542-9f29-bee4d9a75ef9"))
        elif name in ("payload", "configuration", "log_entries", "log_arguments"):
            values.append(bytes(range(7)))
        elif name == "state_id":
            values.append(State.RUNNING)
        elif name == "error_code":
            values.append(Error.INVALID_LENGTH)
        elif name == "start_time":
            values.append(-5)
        elif name == "time":
            values.append(1 << 40)
        else:
            values.append(1)
    return cls(*values)


def test_every_dcp_pdu_type_has_a_layout_of_dcplibs_size():
    assert {t.name for t in PduType} == set(DCPLIB_SIZES)
    for t in PduType:
        want = DCPLIB_SIZES[t.name]
        got = P.MIN_SIZES[t]
        assert (f"{got}+" if P.LAYOUTS[t][2] else got) == want, t.name


@pytest.mark.parametrize("ptype", list(PduType), ids=lambda t: t.name)
def test_round_trip(ptype):
    pdu = _sample(P.PDU_CLASSES[ptype])
    data = P.encode(pdu)
    assert data[0] == ptype
    assert P.decode(data) == pdu


def test_headers_and_byte_order():
    # request: type, seq u16 LE, receiver; then the body
    assert P.encode(P.STC_do_step(0x1234, 7, State.RUNNING, 0x01020304)).hex() == "07341207" + "0b" + "04030201"
    # response: type, resp_seq_id, sender
    assert P.encode(P.RSP_nack(0x0102, 3, 0x0103, Error.INVALID_SEQUENCE_ID)).hex() == "b1020103" + "0301" + "1320"
    # notification: type, sender, state
    assert P.encode(P.NTF_state_changed(1, State.CONFIGURATION)).hex() == "e00101"
    # data: type, seq, data_id, payload
    assert P.encode(P.DAT_input_output(1, 2, b"\xaa")).hex() == "f001000200aa"
    # network information: data id, transport, port, IPv4 as a little-endian u32 of the host-order address
    pdu = P.CFG_target_network_information(6, 1, 1, 0, 8080, P.ip_to_u32("127.0.0.1"))
    assert P.encode(pdu).hex() == "25060001" + "0100" + "00" + "901f" + "0100007f"
    assert P.u32_to_ip(P.ip_to_u32("192.168.1.20")) == "192.168.1.20"
    # UUID: its 16 bytes in textual order
    reg = P.encode(P.STC_register(0, 1, State.ALIVE, P.uuid_bytes("b5279485-720d-4542-9f29-bee4d9a75ef9"), 1, 1, 0))
    assert reg[5:21].hex() == "b5279485720d45429f29bee4d9a75ef9"
    assert P.uuid_text(reg[5:21]) == "b5279485-720d-4542-9f29-bee4d9a75ef9"


@pytest.mark.parametrize("data, reason, header", [
    (b"", "short", None),
    (b"\x03", "short", None),  # a request needs type + seq + receiver
    (b"\x03\x01\x00", "short", None),
    (b"\x03\x01\x00\x01", "bad_length", (3, 1, 1)),  # STC_prepare without state_id: a slave NACKs it
    (b"\x03\x01\x00\x01\x01\x00", "bad_length", (3, 1, 1)),
    (b"\x80\x07\x00\x01" + bytes(MAX_PDU - 3), "oversized", (0x80, 7, 1)),
    (b"\x55\x01\x00\x01\x00", "bad_type", None),
    (b"\xb0\x01\x00", "short", None),
    (b"\xb0\x01\x00\x01\x00", "bad_length", None),  # responses carry no header a master could answer
    (b"\xe0\x01", "bad_length", None),
    (b"\xe0", "short", None),
    (b"\xf0\x00\x00\x01", "short", None),
    (b"\xe0\x01\x55", "bad_value", None),  # NTF_state_changed with a state DCP does not define
    (b"\xb2\x01\x00\x01\x13", "bad_value", None),
    (b"\xb3\x01\x00\x01\x34\x12", "bad_value", None),  # RSP_error_ack with an undefined error code
])
def test_malformed_datagrams_are_refused_with_a_reason(data, reason, header):
    with pytest.raises(P.Malformed) as exc:
        P.decode(data)
    assert exc.value.reason == reason
    assert reason in P.DROP_REASONS
    assert exc.value.header == header


def test_values_of_requests_are_left_to_the_slave():
    # an undefined state id or scope in a request decodes: the slave answers INVALID_STATE_ID / INVALID_SCOPE
    assert P.decode(b"\x03\x01\x00\x01\x55").state_id == 0x55
    assert P.decode(b"\x2b\x01\x00\x01\x01\x00\x07").scope == 7


def test_accept_limits_the_types_a_receiver_takes():
    with pytest.raises(P.Malformed) as exc:
        P.decode(P.encode(P.RSP_ack(1, 1)), accept={PduType.STC_stop})
    assert exc.value.reason == "unexpected"


def test_encode_refuses_more_than_1020_bytes():
    assert len(P.encode(P.DAT_input_output(0, 1, bytes(MAX_PDU - 5)))) == MAX_PDU
    with pytest.raises(P.PduTooLarge, match="DAT_input_output of 1021 bytes"):
        P.encode(P.DAT_input_output(0, 1, bytes(MAX_PDU - 4)))


def test_payload_codec_round_trips_bit_for_bit():
    codec = PayloadCodec([(DataType.float64, 1), (DataType.int32, 1), (DataType.float64, 3), (DataType.uint8, 1)])
    values = [-0.0, -7, (math.pi, 5e-324, -math.inf), 255]
    data = codec.encode(values)
    assert codec.size == len(data) == 8 + 4 + 24 + 1
    back = codec.decode(data)
    assert back[0] == 0.0 and math.copysign(1, back[0]) == -1
    assert back[1:] == [-7, (math.pi, 5e-324, -math.inf), 255]
    nan = struct.unpack("<d", bytes.fromhex("0100000000f8ff7f"))[0]
    assert PayloadCodec([(DataType.float64, 1)]).encode([nan]).hex() == "0100000000f8ff7f"
    with pytest.raises(ValueError, match="payload of 36 bytes, 37 expected"):
        codec.decode(data[:-1])


def test_payload_codec_strings_binaries_and_casts():
    codec = PayloadCodec([(DataType.string, 1), (DataType.binary, 2)])
    data = codec.encode(["kg·m", (b"\x00\x01", b"")])
    assert data == struct.pack("<I", 5) + "kg·m".encode() + struct.pack("<I", 2) + b"\x00\x01" + struct.pack("<I", 0)
    assert codec.decode(data) == ["kg·m", (b"\x00\x01", b"")]
    with pytest.raises(ValueError):
        codec.decode(data + b"\x00")
    # an Int16 sent into a Float64, a Uint8 into an Int32
    target = PayloadCodec([(DataType.float64, 1), (DataType.int32, 1)])
    assert target.decode(struct.pack("<hB", -3, 200), 0, (DataType.int16, DataType.uint8)) == [-3.0, 200]
    assert cast_allowed(DataType.float64, DataType.int32) and not cast_allowed(DataType.float32, DataType.int32)
    assert not cast_allowed(DataType.float64, DataType.string)


def test_check_value_ranges():
    assert check_value(DataType.uint8, 255) == 255
    for dtype, bad in ((DataType.uint8, 256), (DataType.int8, -129), (DataType.int32, 1.5), (DataType.float64, "1"),
                       (DataType.uint16, True), (DataType.string, b"x"), (DataType.float32, 1e39)):
        with pytest.raises(ValueError):
            check_value(dtype, bad)
    assert check_value(DataType.float64, 2, 1) == 2.0
    assert check_value(DataType.int16, [1, 2], 2) == (1, 2)
    with pytest.raises(ValueError, match="3 values for 2 elements"):
        check_value(DataType.int16, [1, 2, 3], 2)
