"""The HIL wire protocol: the document's layout and test vectors, validation, the target's rules, the link.

Tests that need a target process start their own ``comanip target --port 0``
on 127.0.0.1 and always end it.
"""

import math
import re
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from comanip.controller.parameters import make_controller
from comanip.hil_link import comanip_v1 as hp
from comanip.orchestrator.hil.target import TargetServer

from tests.target_process import TargetProcess

DOC = Path(__file__).resolve().parent.parent / "docs" / "hil-protocol.md"
S = 0x1234ABCD
Q0 = (math.pi / 6, 2 * math.pi / 3, 0.0, 0.0)
Q1 = (math.pi / 6 + 1e-7, 2 * math.pi / 3, 0.001, -0.002)
PEER = ("127.0.0.1", 40000)


def _doc():
    return DOC.read_text()


# ---------------------------------------------------------------------------- the document


def test_message_table_and_layouts_match_the_codec():
    text = _doc()
    table = dict((int(t), (name, int(size))) for t, name, size in
                 re.findall(r"^\| (\d) \| (\w+) \| [^|]+ \| (\d+) \|$", text, re.M))
    assert table == {t: (hp.TYPE_NAMES[t], hp.SIZES[t]) for t in hp.TYPE_NAMES}
    sizes = {"u8": 1, "u16": 2, "u32": 4, "u64": 8, "f64": 8, "u8[128]": 128}
    codes = {"I": ("u32", 4), "Q": ("u64", 8), "d": ("f64", 8), "s": ("u8[128]", 128)}
    header = re.search(r"## 3\. Header(.*?)\n## ", text, re.S).group(1)
    rows = re.findall(r"^\| (\d+) \| (\d+) \| (\w+) \| `(\w+)` \|", header, re.M)
    assert [(int(o), int(n), t) for o, n, t, _ in rows] == [
        (0, 4, "u32"), (4, 1, "u8"), (5, 1, "u8"), (6, 2, "u16"), (8, 4, "u32"), (12, 4, "u32"), (16, 4, "u32"),
        (20, 4, "u32")]
    assert hp.HEADER.size == 24
    sections = re.findall(r"### (\w+) \(type (\d), [^,]+, (\d+) bytes\)(.*?)(?=\n### |\n## )", text, re.S)
    assert {name for name, *_ in sections} == set(hp.TYPE_NAMES.values())
    for name, mtype, size, body in sections:
        mtype, size = int(mtype), int(size)
        assert hp.TYPE_NAMES[mtype] == name and hp.SIZES[mtype] == size
        fields = [(int(o), int(n), t) for o, n, t in re.findall(r"^\| (\d+) \| (\d+) \| ([\w\[\]]+) \| `", body, re.M)]
        fmt = re.findall(r"(\d*)([IQds])", hp.STRUCTS[mtype].format[len("!IBBHIIII"):])
        want, offset = [], 24
        for count, code in fmt:
            kind, n = codes[code]
            for _ in range(1 if code == "s" else int(count or 1)):
                want.append((offset, n, kind))
                offset += n
        assert fields == want, name
        assert offset == size and all(sizes[t] == n for _, n, t in fields)


def _vectors():
    c = make_controller({"delay_steps": 0})  # START's delay_steps field is 0
    out0 = c.step(0.0, *Q0)
    out1 = c.step(1e-4, *Q1)
    return [
        hp.encode(hp.START, S, 1, 0, 1, 0, 0.0, 0.0),
        hp.encode(hp.READY, S, 1, 1, 1, 1, 1e-4, 0.01, 0.005, 3.0),
        hp.encode(hp.STEP, S, 2, 0, 0, 0.0, 1e-4, *Q0),
        hp.encode(hp.OUTPUT, S, 2, 2, 0, *out0),
        hp.encode(hp.STEP, S, 3, 0, 1, 1e-4, 1e-4, *Q1),
        hp.encode(hp.OUTPUT, S, 3, 3, 1, *out1),
        hp.encode(hp.STOP, S, 4, 0),
        hp.encode(hp.ACK, S, 4, 4),
    ]


def test_document_test_vectors_are_what_the_codec_and_the_controller_produce():
    blocks = ["".join(b.split()) for b in re.findall(r"```\n([0-9a-f \n]+)```", _doc())]
    vectors = _vectors()
    assert blocks == [v.hex() for v in vectors]
    for v in vectors:
        mtype, session, seq, ack, fields = hp.decode(v, len(v))
        assert session == S and hp.encode(mtype, session, seq, ack, *fields) == v


# ---------------------------------------------------------------------------- validation


def _good_step(**kw):
    return hp.encode(hp.STEP, kw.get("session", S), 2, kw.get("ack", 0), 0, kw.get("t", 0.0), kw.get("h", 1e-4), *Q0)


@pytest.mark.parametrize("reason, data", [
    ("oversized", _good_step() + bytes(hp.MAX_DATAGRAM)),
    ("short", _good_step()[:23]),
    ("bad_magic", b"CMNQ" + _good_step()[4:]),
    ("bad_version", _good_step()[:4] + b"\x02" + _good_step()[5:]),
    ("bad_type", _good_step()[:5] + b"\x09" + _good_step()[6:]),
    ("bad_flags", _good_step()[:6] + b"\x80\x00" + _good_step()[8:]),
    ("bad_length", _good_step()[:8] + (81).to_bytes(4, "big") + _good_step()[12:]),
    ("bad_length", _good_step()[:-1]),
    ("bad_length", hp.encode(hp.STOP, S, 1, 0) + bytes(8)),
    ("bad_value", _good_step(session=0)),
    ("bad_value", _good_step(ack=7)),
    ("bad_value", _good_step(t=math.nan)),
    ("bad_value", _good_step(h=0.0)),
    ("bad_value", hp.encode(hp.START, S, 1, 0, 1, 0, math.nan, 0.0)),
    ("bad_value", hp.encode(hp.START, S, 1, 0, 1, 0, 0.0, -1e-4)),
    ("bad_value", hp.encode(hp.OUTPUT, S, 2, 2, 0, 1.0, math.inf, 0.0, 0.0, 0.0, 0.0, 0.0)),
    ("bad_value", hp.encode(hp.OUTPUT, S, 2, 2, 0, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.5)),
    ("bad_value", hp.encode(hp.READY, S, 1, 1, 2, 1, 1e-4, 0.01, 0.005, 3.0)),
    ("bad_value", hp.encode(hp.ERROR, S, 1, 1, 0, 3, 0, b"")),
    ("unexpected", hp.encode(hp.OUTPUT, S, 2, 2, 0, *([0.0] * 7))),
])
def test_decode_names_what_is_wrong(reason, data):
    buf = bytearray(hp.RECV_BUFFER)
    buf[:len(data)] = data
    with pytest.raises(hp.Malformed) as info:
        hp.decode(buf, len(data), hp.REQUESTS if reason == "unexpected" else None)
    assert info.value.reason == reason


def test_error_text_is_cut_on_a_character_boundary():
    raw = hp.error_text("é" * 100)
    assert len(raw) <= hp.ERROR_TEXT_BYTES and raw.decode("utf-8") == "é" * 64


def test_link_parameters_are_checked_with_named_messages():
    for kw, words in [({"port": 0}, "parameter port = 0 is out of range"),
                      ({"timeout_s": -1.0}, "parameter timeout_s = -1.0"),
                      ({"mode": 2}, "parameter mode = 2"),
                      ({"host": ""}, "parameter host = ''")]:
        args = {"host": "127.0.0.1", "port": 47100, "timeout_s": 1.0, "mode": 1, **kw}
        with pytest.raises(hp.LinkError, match=re.escape(words)):
            hp.Link(**args)


# ---------------------------------------------------------------------------- the target's rules


def _request(server, data, peer=PEER):
    buf = bytearray(hp.RECV_BUFFER)
    buf[:len(data)] = data
    reply = server.handle(buf, len(data), peer)
    return reply, (hp.decode(reply, len(reply), hp.REPLIES) if reply is not None else None)


def test_target_takes_the_host_delay_from_start_and_refuses_one_out_of_range():
    server = TargetServer({})
    _request(server, hp.encode(hp.START, S, 1, 0, 1, 1, 0.0, 0.0))
    assert server.session.params.delay_steps == 1
    ref = make_controller({"delay_steps": 1})
    for k, q in enumerate((Q0, Q1, Q1)):
        _, (t, _, _, _, out) = _request(server, hp.encode(hp.STEP, S, 2 + k, 0, k, k * 1e-4, 1e-4, *q))
        assert t == hp.OUTPUT and out == (k, *ref.step(k * 1e-4, *q))
    _, (t, _, _, _, err) = _request(server, hp.encode(hp.START, S ^ 7, 1, 0, 1, 9, 0.0, 0.0))
    assert t == hp.ERROR and hp.ERROR_CODES[err[0]] == "BAD_PARAMETER"
    assert b"parameter delay_steps = 9 is out of range" in err[3]


def test_target_steps_once_each_answers_repeats_from_its_cache_and_refuses_the_rest():
    server = TargetServer({})
    c = server.counters
    _, (t, _, _, ack, ready) = _request(server, hp.encode(hp.START, S, 1, 0, 1, 0, 0.0, 0.0))
    assert (t, ack, ready) == (hp.READY, 1, (1, 1, 1e-4, 0.01, 0.005, 3.0))
    ref = make_controller({"delay_steps": 0})  # as the START asks
    step0 = hp.encode(hp.STEP, S, 2, 0, 0, 0.0, 1e-4, *Q0)
    r0, (t, _, _, ack, out0) = _request(server, step0)
    assert (t, ack) == (hp.OUTPUT, 2) and out0 == (0, *ref.step(0.0, *Q0))
    again, _ = _request(server, step0)  # retransmission: the identical reply
    assert again == r0
    r1, (_, _, _, _, out1) = _request(server, hp.encode(hp.STEP, S, 3, 0, 1, 1e-4, 1e-4, *Q1))
    assert out1 == (1, *ref.step(1e-4, *Q1))
    # renumbered repeat of step 1: same result, new ack; never recomputed
    _, (t, _, _, ack, out1b) = _request(server, hp.encode(hp.STEP, S, 4, 0, 1, 1e-4, 1e-4, *Q1))
    assert (t, ack, out1b) == (hp.OUTPUT, 4, out1)
    assert c["steps"] == 2 and c["duplicates_answered"] == 2
    # the same step with other inputs: CONFLICT; an older step: dropped; a gap, a wrong time or step: ERROR
    _, (t, _, _, _, err) = _request(server, hp.encode(hp.STEP, S, 5, 0, 1, 1e-4, 1e-4, 0.1, 2.0, 0.0, 0.0))
    assert t == hp.ERROR and hp.ERROR_CODES[err[0]] == "CONFLICT"
    assert _request(server, hp.encode(hp.STEP, S, 6, 0, 0, 0.0, 1e-4, *Q0))[0] is None and c["stale"] == 1
    for data, code in [(hp.encode(hp.STEP, S, 7, 0, 5, 5e-4, 1e-4, *Q1), "OUT_OF_SEQUENCE"),
                       (hp.encode(hp.STEP, S, 8, 0, 2, 3e-4, 1e-4, *Q1), "BAD_TIME"),
                       (hp.encode(hp.STEP, S, 9, 0, 2, 2e-4, 2e-4, *Q1), "BAD_STEP_SIZE"),
                       (hp.encode(hp.STEP, S ^ 1, 10, 0, 2, 2e-4, 1e-4, *Q1), "UNKNOWN_SESSION")]:
        _, (t, session, _, ack, err) = _request(server, data)
        assert t == hp.ERROR and hp.ERROR_CODES[err[0]] == code and ack == hp.HEADER.unpack_from(data)[6]
    # the right session from another address: dropped
    assert _request(server, hp.encode(hp.STEP, S, 11, 0, 2, 2e-4, 1e-4, *Q1), ("127.0.0.1", 1))[0] is None
    assert c["wrong_peer"] == 1 and c["wrong_session"] == 1
    # step 2 still goes through after all that, with the controller's state intact
    _, (_, _, _, _, out2) = _request(server, hp.encode(hp.STEP, S, 12, 0, 2, 2e-4, 1e-4, *Q1))
    assert out2 == (2, *ref.step(2e-4, *Q1))
    # RESET: back to the start state; the same inputs give the same outputs again
    _, (t, _, _, _, _) = _request(server, hp.encode(hp.RESET, S, 13, 0))
    assert t == hp.READY
    assert _request(server, hp.encode(hp.STEP, S, 14, 0, 0, 0.0, 1e-4, *Q0))[1][4] == out0
    # STOP: ACK, a repeat gets the same ACK, then the session is gone
    ack_bytes, (t, _, _, ack, _) = _request(server, hp.encode(hp.STOP, S, 15, 0))
    assert (t, ack) == (hp.ACK, 15) and _request(server, hp.encode(hp.STOP, S, 15, 0))[0] == ack_bytes
    _, (t, _, _, _, err) = _request(server, hp.encode(hp.STEP, S, 16, 0, 1, 1e-4, 1e-4, *Q1))
    assert t == hp.ERROR and hp.ERROR_CODES[err[0]] == "UNKNOWN_SESSION"


def test_target_start_refusals_and_controller_faults():
    server = TargetServer({})
    _, (t, _, _, _, err) = _request(server, hp.encode(hp.START, S, 1, 0, 7, 0, 0.0, 0.0))
    assert t == hp.ERROR and hp.ERROR_CODES[err[0]] == "BAD_PARAMETER"
    assert b"parameter mode = 7 is out of range" in err[3]
    _, (t, _, _, _, err) = _request(server, hp.encode(hp.START, S, 2, 0, 1, 0, 0.0, 2e-4))
    assert t == hp.ERROR and hp.ERROR_CODES[err[0]] == "BAD_STEP_SIZE"
    _, (t, *_rest) = _request(server, hp.encode(hp.START, S, 3, 0, 0, 0, 0.0, 1e-4))
    assert t == hp.READY
    step = hp.encode(hp.STEP, S, 4, 0, 0, 0.0, 1e-4, math.nan, 2.0, 0.0, 0.0)
    first, (t, _, _, _, err) = _request(server, step)
    assert t == hp.ERROR and hp.ERROR_CODES[err[0]] == "CONTROLLER_FAULT" and b"non-finite" in err[3]
    assert _request(server, step)[0] == first  # a repeat: the same error, not a new attempt
    # a duplicate START (same session, seq, address) is answered, the session is not restarted
    s = server.session
    _request(server, hp.encode(hp.START, S, 3, 0, 0, 0, 0.0, 1e-4))
    assert server.session is s


def test_target_refuses_a_start_time_that_cannot_tell_its_steps_apart():
    """issue 24, item 17: START with t_start = 1e308 was taken, then STEP 1 refused with a confusing BAD_TIME."""
    server = TargetServer({})
    limit = hp.max_start_time(1e-4)
    assert limit == pytest.approx(4.5e5, rel=0.01) and math.ulp(limit) <= 1e-6 * 1e-4
    for t_start in (1e308, -1e308, 1.01 * limit):
        _, (t, _, _, _, err) = _request(server, hp.encode(hp.START, S, 1, 0, 1, 0, t_start, 0.0))
        assert t == hp.ERROR and hp.ERROR_CODES[err[0]] == "BAD_PARAMETER" and server.session is None
        assert f"START: t_start = {t_start!r} s is out of range: allowed |t_start| <= ".encode() in err[3]
    t_start = 0.99 * limit  # the largest start times still step
    _, (t, *_rest) = _request(server, hp.encode(hp.START, S, 2, 0, 1, 0, t_start, 0.0))
    assert t == hp.READY
    for k in range(3):
        _, (t, *_rest) = _request(server, hp.encode(hp.STEP, S, 3 + k, 0, k, t_start + k * 1e-4, 1e-4, *Q0))
        assert t == hp.OUTPUT


# ---------------------------------------------------------------------------- a target process


def test_target_process_drops_and_counts_junk_and_answers_repeats_from_the_cache():
    target = TargetProcess()
    try:
        junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        junk.settimeout(0.5)
        addr = (target.host, target.port)
        sent = {"oversized": _good_step() + bytes(600), "short": b"CMNP", "bad_magic": b"\0" * 80,
                "bad_version": _good_step()[:4] + b"\x09" + _good_step()[5:],
                "bad_type": _good_step()[:5] + b"\x00" + _good_step()[6:],
                "bad_flags": _good_step()[:6] + b"\x00\x01" + _good_step()[8:],
                "bad_length": _good_step()[:-8], "bad_value": _good_step(ack=1),
                "unexpected": hp.encode(hp.OUTPUT, S, 1, 1, 0, *([0.0] * 7))}
        for data in sent.values():
            junk.sendto(data, addr)
            junk.sendto(data, addr)  # duplicated
        link = hp.Link(target.host, target.port, timeout_s=2.0)
        link.start(0.0)
        ref = make_controller({"delay_steps": 0})  # Link's default delay_steps is 0 (a Gauss-Seidel host)
        for k in range(3):
            assert link.step(k, k * 1e-4, 1e-4, *Q1) == ref.step(k * 1e-4, *Q1)
        # the host's own retransmission of step 2 (identical datagram): answered from the cache, not recomputed
        link.sock.send(link._tx_step)
        # an out-of-order STEP for step 0 from the host's address, with a new seq: stale, dropped
        link.sock.send(hp.encode(hp.STEP, link.session, 999, 0, 0, 0.0, 1e-4, *Q1))
        assert link.step(3, 3e-4, 1e-4, *Q1) == ref.step(3e-4, *Q1)
        assert link.counters["duplicate"] >= 1  # the cached reply to the retransmission, dropped by the link
        assert link.stop()
        with pytest.raises(socket.timeout):
            junk.recv(2048)  # malformed datagrams are never answered
    finally:
        target.proc.send_signal(signal.SIGINT)
        rc = target.stop()
    assert rc == 0 and "stopped (SIGINT)" in target.output
    counters = target.counters()
    for reason in sent:
        assert counters[reason] == 2, (reason, counters)
    assert counters["stale"] == 1 and counters["duplicates_answered"] >= 1  # more if the link retransmitted
    assert counters["steps"] == 4 and counters["errors_sent"] == 0


def test_link_to_nothing_fails_within_its_timeout_and_says_so():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed below: nothing listens there
    link = hp.Link("127.0.0.1", port, timeout_s=0.3)
    with pytest.raises(hp.LinkError) as info:
        link.start(0.0)
    text = str(info.value)
    assert f"no reply from target 127.0.0.1:{port} to START within timeout_s = 0.3 s" in text
    assert "port unreachable" in text
    waited = float(re.search(r"waited ([\d.]+) s", text).group(1))
    assert waited >= 0.3
    assert not link.stop()  # after a failure: one STOP sent, no wait


def test_link_retransmits_the_identical_datagram_to_a_silent_target():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:
        silent.bind(("127.0.0.1", 0))
        silent.settimeout(1.0)
        link = hp.Link("127.0.0.1", silent.getsockname()[1], timeout_s=0.1)
        words = r"to START within timeout_s = 0.1 s \(waited [\d.]+ s, sent \d+ times\)"
        with pytest.raises(hp.LinkError, match=words):
            link.start(0.0)
        got = [silent.recv(2048) for _ in range(link.counters["sent"])]
    assert len(got) >= 3 and len(set(got)) == 1 and link.counters["retransmits"] == len(got) - 1


# ---------------------------------------------------------------------------- comanip target's command line


def _target_cli(*args):
    return subprocess.run([sys.executable, "-m", "comanip", "target", *args], capture_output=True,
                          text=True, timeout=60)


def test_target_user_errors_are_one_line(tmp_path):
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    try:
        out = _target_cli("--port", str(busy.getsockname()[1]))
    finally:
        busy.close()
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "comanip target: error: cannot serve on udp 127.0.0.1:" in out.stderr and "in use" in out.stderr
    out = _target_cli("--ssv", str(tmp_path / "missing.ssv"))
    assert out.returncode == 2 and out.stderr.startswith("comanip target: error: --ssv ")
    assert "Traceback" not in out.stderr
    bad = tmp_path / "bad.ssv"
    from comanip.orchestrator.system.ssv import write_ssv

    write_ssv(bad, {"Controller.T0": 0.02})
    out = _target_cli("--ssv", str(bad))
    assert out.returncode == 2 and "parameter T0 = 0.02 is out of range" in out.stderr
    write_ssv(bad, {"Controller.bogus": 1.0})
    out = _target_cli("--ssv", str(bad))
    assert out.returncode == 2 and "Controller.bogus" in out.stderr


@pytest.mark.parametrize("kwargs, python, cli", [
    ({"port": 70000}, "port 70000: must be an integer", "--port 70000: must be an integer"),
    ({"write_dcpx": "x.dcpx"}, "write_dcpx: only with dcp ", "--write-dcpx: only with --dcp "),
    ({"dcp": True, "master_timeout": 0.0}, "master_timeout 0: must be in (0, ", "--master-timeout 0: must be in (0, "),
])
def test_the_target_library_names_its_keywords_and_the_command_its_flags(kwargs, python, cli):
    from comanip.orchestrator.errors import UserError
    from comanip.orchestrator.hil.serve import CLI_NAMES, serve

    for names, start in ((None, python), (CLI_NAMES, cli)):
        with pytest.raises(UserError) as caught:
            serve(**kwargs, names=names)
        assert str(caught.value).startswith(start)


def test_target_serves_the_parameters_of_an_ssv(tmp_path):
    from comanip.orchestrator.system.ssv import write_ssv

    ssv = write_ssv(tmp_path / "phi1.ssv", {"Controller.Phi": 1.0, "Plant.m_final": 20.0})
    target = TargetProcess("--ssv", str(ssv))
    try:
        assert "1 Controller.* values from" in target.output and "(1 other entries ignored)" in target.output
        assert "Phi = 1.0 (Psi = 3)" in target.output
        link = hp.Link(target.host, target.port, timeout_s=2.0)
        assert link.start(0.0)["Phi"] == 1.0
        ref = make_controller({"Phi": 1.0, "delay_steps": 0})
        for k in range(60):  # into the first amplification phase, where Psi = 3 shows
            assert link.step(k, k * 1e-4, 1e-4, *Q1) == ref.step(k * 1e-4, *Q1)
        link.stop()
    finally:
        target.stop()
