"""DCP 1.0 PDUs for the UDP_IPv4 transport: one PDU per datagram, little-endian (``docs/dcp-profile.md`` §3).

Every PDU type is a namedtuple class named after it (``STC_do_step(pdu_seq_id, receiver, state_id,
steps)``); ``encode(pdu)`` gives its bytes and ``decode(data)`` validates a datagram and returns the
PDU or raises ``Malformed(reason)``.  Receivers drop a malformed datagram and count it by reason
(``DROP_REASONS``); a request whose header (type, sequence id, receiver) is readable but whose length
is wrong carries that header in ``Malformed.header`` so that a slave can answer RSP_nack
INVALID_LENGTH, as DCP and DCPLib do.

Headers: request ``type_id u8, pdu_seq_id u16, receiver u8``; response ``type_id u8, resp_seq_id u16,
sender u8``; notification ``type_id u8, sender u8``; data ``type_id u8, pdu_seq_id u16, data_id u16``.
IPv4 addresses are the address as a u32 in host order (127.0.0.1 = 0x7F000001), written little-endian
like every other integer; the slave UUID is its 16 bytes in textual order.

Decoding checks structure (known type, exact length or the fixed part of a variable-length PDU, at
most ``MAX_PDU`` bytes) and, for what a slave sends (RSP_*, NTF_*), that state ids and error codes
are defined values.  The values of requests are left to the slave's state machine, because DCP
defines a response (RSP_nack with an error code) for each of them.

Standard library only.
"""

import collections
import socket
import struct
import uuid

from ...plant.errors import Error as ComanipError
from .constants import MAX_PDU, Error, PduType, State

__all__ = [
    "DROP_REASONS", "Malformed", "PduTooLarge", "LAYOUTS", "PDU_CLASSES", "encode", "decode", "pdu_name",
    "ip_to_u32", "u32_to_ip", "uuid_bytes", "uuid_text", "MIN_SIZES",
] + [t.name for t in PduType]

DROP_REASONS = (
    "short",  # shorter than the header of its kind (type + sequence id + receiver/sender/data id)
    "oversized",  # longer than MAX_PDU
    "bad_type",  # type_id DCP does not define
    "bad_length",  # length other than the type's (fixed types) or shorter than its fixed part
    "bad_value",  # RSP_*/NTF_*: a state id or error code DCP does not define
    "unexpected",  # a PDU type this receiver does not take (e.g. a response sent to a slave)
)


class Malformed(ComanipError, ValueError):
    """A datagram that is not a valid PDU; ``reason`` is one of ``DROP_REASONS``.

    ``header`` is ``(type_id, pdu_seq_id, receiver)`` when the datagram is a request whose header
    could be read (so a slave can answer RSP_nack INVALID_LENGTH), else None.
    """

    def __init__(self, reason, detail="", header=None):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.header = header


class PduTooLarge(ComanipError, ValueError):
    """``encode`` refused a PDU longer than MAX_PDU bytes."""


P = PduType
_STC = ("pdu_seq_id", "receiver", "state_id")
_REQ = ("pdu_seq_id", "receiver")
_RSP = ("resp_seq_id", "sender")
_NET = ("pdu_seq_id", "receiver", "data_id", "transport_protocol", "port", "ip_address")

# type -> (struct format of the fixed part after type_id, field names, name of a variable tail or None)
LAYOUTS = {
    P.STC_register: ("<HBB16sBBB", _STC + ("slave_uuid", "op_mode", "major_version", "minor_version"), None),
    P.STC_deregister: ("<HBB", _STC, None),
    P.STC_prepare: ("<HBB", _STC, None),
    P.STC_configure: ("<HBB", _STC, None),
    P.STC_initialize: ("<HBB", _STC, None),
    P.STC_run: ("<HBBq", _STC + ("start_time",), None),  # start_time: Unix time [s], 0 = now
    P.STC_do_step: ("<HBBI", _STC + ("steps",), None),
    P.STC_send_outputs: ("<HBB", _STC, None),
    P.STC_stop: ("<HBB", _STC, None),
    P.STC_reset: ("<HBB", _STC, None),
    P.CFG_time_res: ("<HBII", _REQ + ("numerator", "denominator"), None),  # resolution = num/den [s]
    P.CFG_steps: ("<HBIH", _REQ + ("steps", "data_id"), None),
    P.CFG_input: ("<HBHHQB", _REQ + ("data_id", "pos", "target_vr", "source_data_type"), None),
    P.CFG_output: ("<HBHHQ", _REQ + ("data_id", "pos", "source_vr"), None),
    P.CFG_clear: ("<HB", _REQ, None),
    P.CFG_target_network_information: ("<HBHBHI", _NET, None),
    P.CFG_source_network_information: ("<HBHBHI", _NET, None),
    P.CFG_parameter: ("<HBQB", _REQ + ("parameter_vr", "source_data_type"), "configuration"),
    P.CFG_tunable_parameter: ("<HBHHQB", _REQ + ("param_id", "pos", "parameter_vr", "source_data_type"), None),
    P.CFG_param_network_information: ("<HBHBHI", ("pdu_seq_id", "receiver", "param_id", "transport_protocol",
                                                  "port", "ip_address"), None),
    P.CFG_logging: ("<HBBBB", _REQ + ("log_category", "log_level", "log_mode"), None),
    P.CFG_scope: ("<HBHB", _REQ + ("data_id", "scope"), None),
    P.INF_state: ("<HB", _REQ, None),
    P.INF_error: ("<HB", _REQ, None),
    P.INF_log: ("<HBBB", _REQ + ("log_category", "log_max_num"), None),
    P.RSP_ack: ("<HB", _RSP, None),
    P.RSP_nack: ("<HBHH", _RSP + ("exp_seq_id", "error_code"), None),
    P.RSP_state_ack: ("<HBB", _RSP + ("state_id",), None),
    P.RSP_error_ack: ("<HBH", _RSP + ("error_code",), None),
    P.RSP_log_ack: ("<HB", _RSP, "log_entries"),  # entries: time i64, template_id u8, arguments
    P.NTF_state_changed: ("<BB", ("sender", "state_id"), None),
    P.NTF_log: ("<BqB", ("sender", "time", "template_id"), "log_arguments"),
    P.DAT_input_output: ("<HH", ("pdu_seq_id", "data_id"), "payload"),
    P.DAT_parameter: ("<HH", ("pdu_seq_id", "param_id"), "configuration"),
}
del _STC, _REQ, _RSP, _NET

_STRUCTS = {t: struct.Struct(fmt) for t, (fmt, _, _) in LAYOUTS.items()}
# the whole PDU's size (fixed types) or its fixed part (types with a variable tail) [bytes]
MIN_SIZES = {t: 1 + s.size for t, s in _STRUCTS.items()}
_VARIABLE = frozenset(t for t, (_, _, tail) in LAYOUTS.items() if tail)
_RESPONSES = frozenset(t for t in P if 0xB0 <= t <= 0xB4)
_REQUESTS = frozenset(t for t in P if t < 0x90)
_HEADER = struct.Struct("<BHB")  # requests and responses
_STATES = frozenset(State)
_ERRORS = frozenset(Error)


def _make_class(ptype, names, tail):
    fields = names + ((tail,) if tail else ())
    cls = collections.namedtuple(ptype.name, fields)
    cls.type_id = ptype
    cls.__doc__ = f"{ptype.name} (type_id 0x{ptype:02X}): " + ", ".join(fields)
    return cls


PDU_CLASSES = {t: _make_class(t, names, tail) for t, (_, names, tail) in LAYOUTS.items()}
globals().update({t.name: cls for t, cls in PDU_CLASSES.items()})
del P


def pdu_name(type_id):
    """``STC_do_step`` for 0x07; ``type 0x55`` for a type DCP does not define."""
    try:
        return PduType(type_id).name
    except ValueError:
        return f"type 0x{type_id:02X}"


def encode(pdu):
    """The datagram (bytes) of ``pdu``, an instance of one of the PDU classes.

    Raises PduTooLarge if it would be longer than MAX_PDU, struct.error if a field does not fit its
    type (e.g. a negative sequence id).
    """
    ptype = pdu.type_id
    st = _STRUCTS[ptype]
    if ptype in _VARIABLE:
        data = bytes((ptype,)) + st.pack(*pdu[:-1]) + bytes(pdu[-1])
    else:
        data = bytes((ptype,)) + st.pack(*pdu)
    if len(data) > MAX_PDU:
        raise PduTooLarge(f"{ptype.name} of {len(data)} bytes is longer than the {MAX_PDU} bytes allowed")
    return data


def decode(data, accept=None):
    """Validate one datagram ``data`` (bytes-like) and return its PDU; Malformed otherwise.

    ``accept``: the PDU types this receiver takes; others raise Malformed("unexpected"), because DCP
    gives a receiver nothing to answer to them (a slave given a response PDU drops it).
    """
    n = len(data)
    if n == 0:
        raise Malformed("short", "empty datagram")
    ptype = data[0]
    st = _STRUCTS.get(ptype)
    if st is None:
        raise Malformed("bad_type", pdu_name(ptype))
    if accept is not None and ptype not in accept:
        raise Malformed("unexpected", pdu_name(ptype))
    header = None
    if ptype in _REQUESTS and n >= 4:
        header = _HEADER.unpack_from(data, 0)
    if n > MAX_PDU:
        raise Malformed("oversized", f"{pdu_name(ptype)} of {n} bytes (at most {MAX_PDU})", header)
    size = 1 + st.size
    if n < size or (n != size and ptype not in _VARIABLE):
        head = 4 if ptype in _REQUESTS or ptype in _RESPONSES else (2 if ptype < 0xF0 else 5)
        reason = "short" if n < head else "bad_length"
        raise Malformed(reason, f"{pdu_name(ptype)} of {n} bytes ({'at least ' if ptype in _VARIABLE else ''}"
                                f"{size} expected)", header if reason == "bad_length" else None)
    cls = PDU_CLASSES[ptype]
    fields = st.unpack_from(data, 1)
    if ptype in _VARIABLE:
        pdu = cls._make(fields + (bytes(data[size:]),))
    else:
        pdu = cls._make(fields)
    if ptype >= 0xB0 and ptype < 0xF0:
        _check_slave_values(pdu)
    return pdu


def _check_slave_values(pdu):
    state = getattr(pdu, "state_id", None)
    if state is not None and state not in _STATES:
        raise Malformed("bad_value", f"{pdu.type_id.name} with state_id 0x{state:02X}")
    code = getattr(pdu, "error_code", None)
    if code is not None and code not in _ERRORS:
        raise Malformed("bad_value", f"{pdu.type_id.name} with error_code 0x{code:04X}")


def ip_to_u32(host):
    """The u32 of a dotted IPv4 address (``"127.0.0.1"`` -> 0x7F000001); OSError for anything else."""
    return struct.unpack("!I", socket.inet_aton(host))[0]


def u32_to_ip(value):
    """The dotted IPv4 address of a u32 (0x7F000001 -> ``"127.0.0.1"``)."""
    return socket.inet_ntoa(struct.pack("!I", value))


def uuid_bytes(text):
    """The 16 bytes of a UUID as STC_register carries them (textual order)."""
    return uuid.UUID(text).bytes


def uuid_text(raw):
    """The lower-case textual form of 16 UUID bytes."""
    return str(uuid.UUID(bytes=bytes(raw)))
