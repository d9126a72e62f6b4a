"""``comanip target --dcp`` listens only to its master during a session (issue 32, items 7 and 8).

An injector on another port of the loopback interface sends what a hostile local process would: INF_state for
every receiver id 0..255 (which would reveal the session's receiver and sequence ids in a NACK), INF_state and
requests for a run of sequence ids (which would consume the master's), DAT_input_output for data ids 0..3 (which
would set inputs, or keep a dead master's session alive).  Checked: the injector gets no answer at all, every one
of its PDUs is counted as ``foreign_source``, a live session finishes bit for bit equal to an undisturbed one, and
a killed master's session ends after ``--master-timeout`` of its own silence although the injector floods on; a
new master from another port is then served.
"""

import math
import socket
import threading
import time

from comanip.controller.interface import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
from comanip.hil_link import comanip_dcp as cd
from comanip.hil_link.dcp import pdu as P
from comanip.hil_link.dcp.constants import OpMode, State
from comanip.orchestrator.hil.process import DcpMasterProcess, free_udp_port

from tests.target_process import TargetProcess

H = 1e-4
STEPS = 60
INPUTS, OUTPUTS = list(CONTROLLER_INPUTS), list(CONTROLLER_OUTPUTS)


def _samples(k):
    return math.pi / 6 + 1e-6 * k, 2 * math.pi / 3 - 2e-7 * k, 0.01 + 1e-5 * math.sin(k / 50), -0.002


def _link(target):
    desc = cd.controller_description(CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, H, target.host, target.port)
    return cd.DcpLink(target.host, target.port, 2.0, 1, 0, desc, INPUTS, OUTPUTS, op_mode=OpMode.NRT)


def _hostile_pdus(seq0):
    """What the injector sends between two steps: INF_state to every receiver id, INF_state and STC_stop over a
    run of sequence ids from ``seq0`` on, DAT_input_output of 4 float64 for data ids 0..3."""
    pdus = [P.encode(P.INF_state(seq0, receiver)) for receiver in range(256)]
    pdus += [P.encode(P.INF_state((seq0 + i) & 0xFFFF, 1)) for i in range(200)]
    pdus += [P.encode(P.STC_stop((seq0 + i) & 0xFFFF, 1, State.RUNNING)) for i in range(20)]
    payload = b"\x00" * 8 * len(INPUTS)
    pdus += [P.encode(P.DAT_input_output(seq, data_id, payload)) for data_id in range(4) for seq in range(5)]
    return pdus


def _answers(sock, wait_s=0.2):
    sock.settimeout(wait_s)
    got = []
    try:
        while True:
            got.append(sock.recv(2048))
    except OSError:  # the timeout: nothing (more) came
        return got


def _session(disturbed):
    """The outputs of STEPS steps of a session and the target's counters, with the injector or without."""
    target = TargetProcess("--dcp")
    injector = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    injector.bind(("127.0.0.1", 0))
    link = _link(target)
    outputs, answers, sent = [], [], 0
    try:
        link.start(0.0)
        for k in range(STEPS):
            if disturbed and k % 20 == 10:
                for i, data in enumerate(_hostile_pdus(link.master.seq)):
                    injector.sendto(data, (target.host, target.port))
                    sent += 1
                    if i % 32 == 31:
                        time.sleep(0.002)  # (a burst beyond the socket's buffer would be lost, not refused)
                answers += _answers(injector)
            outputs.append(link.step(k, k * H, H, *_samples(k)))
        assert link.stop() is True
    finally:
        injector.close()
        link.close()
        target.stop()
    return outputs, answers, sent, target.counters()


def test_a_live_session_is_deaf_to_other_processes_and_ends_as_undisturbed():
    clean, _, _, clean_counters = _session(disturbed=False)
    disturbed, answers, sent, counters = _session(disturbed=True)
    print(f"injected {sent} PDUs from another port: {counters['foreign_source']} dropped, {len(answers)} answered")
    assert sent == 3 * (256 + 200 + 20 + 20)
    assert answers == []  # no NACK, no state ack: nothing tells the session's ids
    # every datagram beyond the clean session's is the injector's, and every one was dropped as foreign
    assert counters["foreign_source"] == counters["received"] - clean_counters["received"] > 0.9 * sent
    assert clean_counters["foreign_source"] == 0
    assert [[v.hex() for v in row] for row in disturbed] == [[v.hex() for v in row] for row in clean]
    assert counters["steps"] == clean_counters["steps"] == STEPS
    assert counters["nacks"] == clean_counters["nacks"] == 0


def test_a_dead_masters_session_ends_after_its_own_silence_despite_a_flood():
    timeout_s = 1.0
    target = TargetProcess("--dcp", "--master-timeout", str(timeout_s))
    stop = threading.Event()
    flooded = [0]

    def flood():
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        payload = b"\x00" * 8 * len(INPUTS)
        seq = 0
        while not stop.is_set():
            for data_id in range(4):
                sock.sendto(P.encode(P.DAT_input_output(seq & 0xFFFF, data_id, payload)), (target.host, target.port))
                flooded[0] += 1
            seq += 1
            time.sleep(0.1)
        sock.close()

    masters, flooder = [], threading.Thread(target=flood, daemon=True)
    try:
        masters.append(DcpMasterProcess(target, free_udp_port()))
        assert masters[0].wait_stepping()
        flooder.start()
        mark = target.mark()
        killed = masters[0].kill()
        line = target.wait_for(r"ended: master vanished \(the master 127\.0\.0\.1:\d+ sent nothing for ([\d.]+) s",
                               10, since=mark)
        detected = time.monotonic() - killed
        print(f"kill -> session ended {detected:.3f} s later under a flood (--master-timeout {timeout_s:g} s)")
        assert timeout_s <= detected < timeout_s + 2.0
        assert float(line.group(1)) < timeout_s + 1.0  # the master's own silence, not the flood's
        masters.append(DcpMasterProcess(target, free_udp_port(), 200))  # a new master, another port, still flooded
        status, out, err = masters[1].finish()
        assert status == 0 and out.split() == ["stepping", "stopped"], err
    finally:
        stop.set()
        for m in masters:
            m.kill()
        target.stop()
    c = target.counters()
    assert c["masters_vanished"] == 1 and c["foreign_source"] > 0 and flooded[0] > 0
