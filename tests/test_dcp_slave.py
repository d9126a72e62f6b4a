"""The DCP slave state machine (hil_link.dcp.statemachine.SlaveCore) and the UDP slave around it.

SlaveCore is driven with raw datagrams and a fake clock; its answers to malformed and refused PDUs
are the ones DCPLib's dcpslave gives (measured; test_dcp_interop.py measures them again live).
"""

import math
import socket
import struct

import pytest
from comanip.hil_link.dcp import pdu as P
from comanip.hil_link.dcp.constants import Error, OpMode, PduType, Scope, State, TransportProtocol
from comanip.hil_link.dcp.slave import Slave
from comanip.hil_link.dcp.statemachine import SLAVE_DROP_REASONS, SlaveCore

from tests.dcp_support import dummy_description, dummy_step, example_like_description, probe_cases

MASTER = ("127.0.0.1", 40001)
OTHER = ("127.0.0.1", 40002)
LO = P.ip_to_u32("127.0.0.1")


class Clock:
    def __init__(self):
        self.mono = 100.0
        self.wall = 1.7e9

    def advance(self, dt):
        self.mono += dt
        self.wall += dt


def decoded(out):
    return [(P.decode(data), addr) for data, addr in out]


def types(out):
    return [(P.decode(d).type_id.name, getattr(P.decode(d), "state_id", None)) for d, _ in out]


class Driver:
    """Sends requests with consecutive sequence ids to a SlaveCore."""

    def __init__(self, core, seq=0, dcp_id=1):
        self.core, self.seq, self.dcp_id = core, seq, dcp_id

    def send(self, cls, *fields, source=MASTER):
        pdu = cls(self.seq, self.dcp_id, *fields)
        self.seq = (self.seq + 1) & 0xFFFF
        return self.core.handle(P.encode(pdu), source)

    def state_cmd(self, cls, *fields):
        return self.send(cls, self.core.state, *fields)


def configured_dummy(op_mode=OpMode.NRT, clock=None, step=dummy_step, port=5000, steps=1):
    """A dummy SlaveCore taken to CONFIGURED with inputs (u, n) in data id 1, outputs (y, m, t) in data id 2."""
    kw = {} if clock is None else {"mono": lambda: clock.mono, "wall": lambda: clock.wall}
    core = SlaveCore(dummy_description(port=port), step, **kw)
    d = Driver(core)
    uid = P.uuid_bytes(core.description.uuid)
    d.send(P.STC_register, State.ALIVE, uid, op_mode, 1, 0)
    for cls, fields in ((P.CFG_time_res, (1, 10000)), (P.CFG_scope, (1, Scope.Initialization_Run_NonRealTime)),
                        (P.CFG_input, (1, 0, 10, 9)), (P.CFG_input, (1, 1, 11, 6)),
                        (P.CFG_source_network_information, (1, TransportProtocol.UDP_IPv4, port, LO)),
                        (P.CFG_scope, (2, Scope.Initialization_Run_NonRealTime)), (P.CFG_output, (2, 0, 20)),
                        (P.CFG_output, (2, 1, 21)), (P.CFG_output, (2, 2, 22)), (P.CFG_steps, (steps, 2)),
                        (P.CFG_target_network_information, (2, TransportProtocol.UDP_IPv4, MASTER[1], LO))):
        out = d.send(cls, *fields)
        assert types(out) == [("RSP_ack", None)], (cls, decoded(out))
    assert types(d.state_cmd(P.STC_prepare)) == [("RSP_ack", None), ("NTF_state_changed", State.PREPARING),
                                                  ("NTF_state_changed", State.PREPARED)]
    assert types(d.state_cmd(P.STC_configure))[-1] == ("NTF_state_changed", State.CONFIGURED)
    assert core.listen == {("127.0.0.1", port)}
    return core, d


def test_answers_to_refused_and_malformed_pdus_are_dcplibs():
    core = SlaveCore(example_like_description(port=5000), lambda k, t, dt, u: {})
    cases = probe_cases(core.description.uuid, OpMode.SRT, 5000)
    got = [[d.hex() for d, _ in core.handle(data, MASTER)] for _, data, _ in cases]
    assert got == [answers for _, _, answers in cases]
    c = core.counters
    assert (c["wrong_receiver"], c["unknown_data_id"], c["oversized"], c["bad_length"]) == (1, 1, 1, 4)
    assert core.nacks_by_error["INVALID_SEQUENCE_ID"] == 3
    assert core.state is State.ALIVE


@pytest.mark.parametrize("data, reason", [
    (b"", "short"), (b"\x03", "short"), (b"\x03\x01\x00", "short"),  # DCPLib: answers from its stale buffer
    (b"\x55\x01\x00\x01\x00", "bad_type"), (P.encode(P.RSP_ack(0, 1)), "unexpected"),  # DCPLib: aborts
    (P.encode(P.NTF_state_changed(1, State.RUNNING)), "unexpected"),
])
def test_what_dcplib_cannot_take_is_dropped_and_counted(data, reason):
    core = SlaveCore(example_like_description(port=5000), lambda k, t, dt, u: {})
    assert core.handle(data, MASTER) == []
    assert core.counters[reason] == 1 and reason in SLAVE_DROP_REASONS


def test_nrt_life_cycle_notifications_and_values():
    seen = []

    def step(k, t, dt, inputs):
        seen.append((k, t, dt, dict(inputs)))
        return dummy_step(k, t, dt, inputs)

    core, d = configured_dummy(step=step)
    assert types(d.state_cmd(P.STC_run, 0)) == [("RSP_ack", None), ("NTF_state_changed", State.SYNCHRONIZING),
                                               ("NTF_state_changed", State.SYNCHRONIZED)]
    assert types(d.state_cmd(P.STC_run, 0)) == [("RSP_ack", None), ("NTF_state_changed", State.RUNNING)]
    for k in range(3):
        payload = struct.pack("<di", 0.5 * k, 10 * k)
        assert core.handle(P.encode(P.DAT_input_output(k, 1, payload)), OTHER) == []
        out = d.state_cmd(P.STC_do_step, 2 if k == 2 else 1)
        assert types(out) == [("RSP_ack", None), ("NTF_state_changed", State.COMPUTING),
                              ("NTF_state_changed", State.COMPUTED)]
        out = decoded(d.state_cmd(P.STC_send_outputs))
        assert [p.type_id.name for p, _ in out] == ["RSP_ack", "NTF_state_changed", "DAT_input_output",
                                                    "NTF_state_changed"]
        assert [p.state_id for p, _ in out if p.type_id == PduType.NTF_state_changed] == [State.SENDING_D,
                                                                                         State.RUNNING]
        dat, where = out[2]
        assert where == MASTER and dat.pdu_seq_id == k and dat.data_id == 2
        y, m, t = struct.unpack("<did", dat.payload)
        assert (y, m, t) == (2 * 0.5 * k + k, 10 * k + 1, k * 1e-4)
    assert [s[:3] for s in seen] == [(0, 0.0, 1e-4), (1, 1e-4, 1e-4), (2, 2e-4, 2e-4)]
    assert seen[1][3] == {"u": 0.5, "n": 10}
    assert types(d.state_cmd(P.STC_stop)) == [("RSP_ack", None), ("NTF_state_changed", State.STOPPING),
                                              ("NTF_state_changed", State.STOPPED)]
    assert core.listen == set()
    assert types(d.state_cmd(P.STC_deregister)) == [("RSP_ack", None), ("NTF_state_changed", State.ALIVE)]
    assert core.counters["data_in"] == 3 and core.counters["steps"] == 3


def test_responses_go_to_the_requester_notifications_to_where_register_came_from():
    core, d = configured_dummy()
    out = decoded(d.send(P.STC_run, State.CONFIGURED, 0, source=OTHER))
    assert [(p.type_id.name, addr) for p, addr in out] == [("RSP_ack", OTHER), ("NTF_state_changed", MASTER),
                                                           ("NTF_state_changed", MASTER)]


def test_data_checks_length_staleness_and_gaps():
    core, d = configured_dummy()
    good = struct.pack("<di", 1.0, 2)
    for data in (P.DAT_input_output(5, 1, good[:-1]), P.DAT_input_output(5, 1, good + b"\x00")):
        assert core.handle(P.encode(data), OTHER) == []
    assert core.counters["data_bad_length"] == 2
    core.handle(P.encode(P.DAT_input_output(5, 1, good)), OTHER)
    core.handle(P.encode(P.DAT_input_output(5, 1, struct.pack("<di", 9.0, 9))), OTHER)  # repeated id
    core.handle(P.encode(P.DAT_input_output(4, 1, struct.pack("<di", 9.0, 9))), OTHER)  # older
    assert core.counters["stale_data"] == 2 and core.values[10] == 1.0
    core.handle(P.encode(P.DAT_input_output(7, 1, struct.pack("<di", 3.0, 4))), OTHER)  # 6 was lost
    assert core.counters["data_gaps"] == 1 and (core.values[10], core.values[11]) == (3.0, 4)
    core.handle(P.encode(P.DAT_input_output(8, 2, good)), OTHER)  # data id 2 is an output
    assert core.counters["unknown_data_id"] == 1


def test_srt_steps_on_the_clock_counts_lateness_and_sends_every_steps_outputs():
    clock = Clock()
    core, d = configured_dummy(OpMode.SRT, clock=clock, steps=2)
    start = int(clock.wall) + 2
    out = d.state_cmd(P.STC_run, start)
    assert types(out)[-1] == ("NTF_state_changed", State.SYNCHRONIZING)
    assert core.next_tick == pytest.approx(clock.mono + (start - clock.wall))
    assert core.tick(clock.mono) == []
    clock.advance(start - clock.wall)
    out = decoded(core.tick(clock.mono))  # the first step: SYNCHRONIZED; outputs only every 2nd step
    assert [(p.type_id.name, getattr(p, "state_id", None)) for p, _ in out] == [("NTF_state_changed",
                                                                                State.SYNCHRONIZED)]
    assert types(d.state_cmd(P.STC_run, 0)) == [("RSP_ack", None), ("NTF_state_changed", State.RUNNING)]
    clock.advance(1e-4)
    out = decoded(core.tick(clock.mono))
    assert [p.type_id.name for p, _ in out] == ["DAT_input_output"] and core.k == 2
    clock.advance(5.2e-4)  # 5 steps due at once, 4.2 ... 0.2 periods late: 4 of them late
    out = decoded(core.tick(clock.mono))
    assert len(out) == 2 and core.k == 7
    assert core.counters["late_steps"] == 4 and core.max_late_s == pytest.approx(4.2e-4)
    assert types(d.state_cmd(P.STC_stop))[-1] == ("NTF_state_changed", State.STOPPED) and core.next_tick is None


def test_hard_real_time_is_refused_even_when_described():
    desc = dummy_description(port=5000)
    desc.hard_real_time = True
    core = SlaveCore(desc, dummy_step)
    out = decoded(core.handle(P.encode(P.STC_register(0, 1, State.ALIVE, P.uuid_bytes(desc.uuid), OpMode.HRT, 1, 0)),
                              MASTER))
    assert out == [(P.RSP_nack(0, 1, 1, Error.INVALID_OP_MODE), MASTER)] and core.state is State.ALIVE


def test_srt_refuses_a_start_time_in_the_past():
    clock = Clock()
    core, d = configured_dummy(OpMode.SRT, clock=clock)
    out = decoded(d.state_cmd(P.STC_run, int(clock.wall) - 5))
    assert out[0][0].type_id == PduType.RSP_nack and out[0][0].error_code == Error.INVALID_START_TIME


def test_a_failing_step_is_error_handling_then_error_resolved_then_reset():
    def step(k, t, dt, inputs):
        raise ZeroDivisionError("boom")

    core, d = configured_dummy(step=step)
    d.state_cmd(P.STC_run, 0)
    d.state_cmd(P.STC_run, 0)
    out = d.state_cmd(P.STC_do_step, 1)
    assert types(out) == [("RSP_ack", None), ("NTF_state_changed", State.COMPUTING),
                          ("NTF_state_changed", State.ERROR_HANDLING), ("NTF_state_changed", State.ERROR_RESOLVED)]
    assert "ZeroDivisionError('boom')" in core.fault
    rsp = decoded(d.send(P.INF_error))[0][0]
    assert rsp.type_id == PduType.RSP_error_ack and rsp.error_code == Error.PROTOCOL_ERROR_GENERIC
    assert types(d.state_cmd(P.STC_reset)) == [("RSP_ack", None), ("NTF_state_changed", State.CONFIGURATION)]
    # after STC_reset DCPLib's slave expects the sequence id after STC_register's again
    assert decoded(d.send(P.INF_state))[0][0].type_id == PduType.RSP_nack
    d.seq = 1
    assert decoded(d.send(P.INF_state))[0][0] == P.RSP_state_ack(1, 1, State.CONFIGURATION)


def test_outputs_the_step_returns_are_checked():
    core, d = configured_dummy(step=lambda k, t, dt, u: {"m": 2 ** 40})
    d.state_cmd(P.STC_run, 0)
    d.state_cmd(P.STC_run, 0)
    assert types(d.state_cmd(P.STC_do_step, 1))[-1] == ("NTF_state_changed", State.ERROR_RESOLVED)
    assert "is not a int32" in core.fault


def test_nrt_steps_must_match_the_description():
    core, d = configured_dummy()
    d.state_cmd(P.STC_run, 0)
    d.state_cmd(P.STC_run, 0)
    rsp = decoded(d.state_cmd(P.STC_do_step, 11))[0][0]  # NonRealTime: 1..10 steps
    assert rsp.type_id == PduType.RSP_nack and rsp.error_code == Error.INVALID_STEPS


def test_initialization_outputs():
    core, d = configured_dummy()
    core._initialize_fn = lambda inputs: {"y": -1.5}
    assert types(d.state_cmd(P.STC_initialize)) == [("RSP_ack", None), ("NTF_state_changed", State.INITIALIZING),
                                                    ("NTF_state_changed", State.INITIALIZED)]
    out = decoded(d.state_cmd(P.STC_send_outputs))
    assert [p.type_id.name for p, _ in out] == ["RSP_ack", "NTF_state_changed", "DAT_input_output",
                                                "NTF_state_changed"]
    assert struct.unpack("<did", out[2][0].payload)[0] == -1.5 and core.state is State.CONFIGURED


def test_structural_parameter_resizes_its_variables():
    from comanip.hil_link.dcp import dcpx
    from comanip.hil_link.dcp.constants import DataType

    desc = example_like_description(port=5000)
    desc.non_real_time = dcpx.NonRealTime()
    desc.variables = [dcpx.Variable("y", 1, "Output", DataType.float64, dimensions=(("linkedVR", 3),)),
                      dcpx.Variable("a", 2, "Input", DataType.float64, (0.0,), dimensions=(("linkedVR", 3),)),
                      dcpx.Variable("dim", 3, "StructuralParameter", DataType.uint16, (2,))]
    core = SlaveCore(desc, lambda k, t, dt, u: {"y": tuple(x + 1 for x in u["a"])})
    assert core.values[2] == (0.0, 0.0)
    d = Driver(core)
    d.send(P.STC_register, State.ALIVE, P.uuid_bytes(desc.uuid), OpMode.NRT, 1, 0)
    assert types(d.send(P.CFG_parameter, 3, 1, struct.pack("<H", 4))) == [("RSP_ack", None)]
    assert core.values[2] == (0.0,) * 4
    bad = decoded(d.send(P.CFG_parameter, 3, 1, struct.pack("<I", 4)))[0][0]
    assert bad.error_code == Error.INVALID_LENGTH


def test_udp_slave_answers_from_its_control_port_and_sends_data_from_it():
    desc = dummy_description(port=0)
    with Slave(desc, dummy_step) as slave:
        assert desc.control_port == slave.port != 0
        master = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        master.bind(("127.0.0.1", 0))
        master.settimeout(2.0)
        slave.start()
        try:
            uid = P.uuid_bytes(desc.uuid)
            master.sendto(P.encode(P.STC_register(0, 1, State.ALIVE, uid, OpMode.NRT, 1, 0)), ("127.0.0.1", slave.port))
            for want in (P.RSP_ack(0, 1), P.NTF_state_changed(1, State.CONFIGURATION)):
                data, addr = master.recvfrom(2048)
                assert P.decode(data) == want and addr == ("127.0.0.1", slave.port)
        finally:
            master.close()
            slave.stop()
    assert math.isfinite(slave.core.max_late_s)


def test_takeover_ends_a_vanished_masters_session_only_when_asked_for_and_only_for_a_valid_register():
    uid = P.uuid_bytes(dummy_description().uuid)
    clock = Clock()
    for takeover in (False, True):
        core = SlaveCore(dummy_description(port=5000), dummy_step, takeover=takeover, master_timeout_s=2.0,
                         mono=lambda: clock.mono)
        first = Driver(core)
        first.send(P.STC_register, State.ALIVE, uid, OpMode.NRT, 1, 0)
        assert core.state is State.CONFIGURATION and core.master == MASTER
        newcomer = Driver(core, seq=0)
        # another UUID or a state id other than ALIVE never takes over
        out = newcomer.send(P.STC_register, State.ALIVE, bytes(16), OpMode.NRT, 1, 0, source=OTHER)
        assert core.master == MASTER and core.counters["takeovers"] == 0 and types(out) == [("RSP_nack", None)]
        # a live master (heard from within master_timeout_s) keeps its session, takeover or not (issue 24, item 15)
        clock.advance(1.9)
        out = newcomer.send(P.STC_register, State.ALIVE, uid, OpMode.NRT, 1, 0, source=OTHER)
        assert decoded(out)[0][0].error_code == Error.PROTOCOL_ERROR_PDU_NOT_ALLOWED_IN_THIS_STATE
        assert core.master == MASTER and core.counters["takeovers"] == 0
        assert core.counters["takeovers_refused"] == (1 if takeover else 0)
        if not takeover:  # DCP: a slave in a session refuses STC_register, consuming its sequence id
            clock.advance(2.1)
            out = newcomer.send(P.STC_register, State.ALIVE, uid, OpMode.NRT, 1, 0, source=OTHER)
            assert decoded(out)[0][0].error_code == Error.PROTOCOL_ERROR_PDU_NOT_ALLOWED_IN_THIS_STATE
            assert core.master == MASTER
            continue
        assert types(first.send(P.INF_state)) == [("RSP_state_ack", State.CONFIGURATION)]  # undisturbed, heard now
        clock.advance(2.1)  # silent for longer than master_timeout_s: vanished
        out = newcomer.send(P.STC_register, State.ALIVE, uid, OpMode.NRT, 1, 0, source=OTHER)
        assert core.counters["takeovers"] == 1 and core.abandoned.startswith(f"STC_register from {OTHER[0]}:"
                                                                             f"{OTHER[1]}, the master silent for 2.1")
        assert core.state is State.CONFIGURATION and core.master == OTHER
        assert decoded(out) == [(P.RSP_ack(2, 1), OTHER), (P.NTF_state_changed(1, State.CONFIGURATION), OTHER)]
        # the new master's session goes on; the old master's requests are out of sequence now
        assert types(newcomer.send(P.INF_state)) == [("RSP_state_ack", State.CONFIGURATION)]
        assert types(first.send(P.INF_state)) == [("RSP_nack", None)]
        # a running session is taken over too, its soft-real-time clock stopped and its sockets given up
        srt_clock = Clock()
        core, d = configured_dummy(op_mode=OpMode.SRT, clock=srt_clock)
        core.takeover, core.master_timeout_s = True, 2.0
        d.state_cmd(P.STC_run, 0)
        assert core.next_tick is not None and core.listen
        generation = core.listen_generation
        srt_clock.advance(3.0)
        Driver(core, seq=7).send(P.STC_register, State.ALIVE, uid, OpMode.NRT, 1, 0, source=OTHER)
        assert core.next_tick is None and core.listen == set() and core.listen_generation > generation
        assert core.state is State.CONFIGURATION and core.op_mode is OpMode.NRT and core.counters["takeovers"] == 1


def test_a_master_that_starts_again_on_its_port_registers_at_once():
    """DCPLib's example master uses a fixed port: started again, its STC_register comes from the same address."""
    uid = P.uuid_bytes(dummy_description().uuid)
    core, d = configured_dummy()
    core.takeover = True
    out = Driver(core, seq=0).send(P.STC_register, State.ALIVE, uid, OpMode.NRT, 1, 0)  # source: MASTER again
    assert core.counters["reregisters"] == 1 and core.state is State.CONFIGURATION and core.master == MASTER
    assert decoded(out) == [(P.RSP_ack(0, 1), MASTER), (P.NTF_state_changed(1, State.CONFIGURATION), MASTER)]


def test_a_silent_master_is_taken_as_vanished_after_its_timeout():
    clock = Clock()
    core, d = configured_dummy(op_mode=OpMode.SRT, clock=clock)
    with pytest.raises(ValueError, match="master_timeout_s"):
        SlaveCore(dummy_description(port=5000), dummy_step, master_timeout_s=0.0)
    assert core.check_master() is None  # no timeout set: DCP waits for its master for ever
    clock.advance(1000.0)
    assert core.check_master() is None and core.state is State.CONFIGURED
    core.master_timeout_s = 1.5
    d.state_cmd(P.STC_run, 0)
    for seq in range(3):  # data from the master (the inputs it configured, from any socket) keeps its session on
        clock.advance(1.0)
        core.handle(P.encode(P.DAT_input_output(seq, 1, struct.pack("<di", 1.0, 2))), ("127.0.0.1", 40999))
        assert core.counters["data_in"] == seq + 1
        assert core.check_master() is None and core.state is not State.ALIVE
    clock.advance(1.4)
    assert core.check_master() is None
    clock.advance(0.2)  # 1.6 s without a word
    reason = core.check_master()
    assert reason == f"the master {MASTER[0]}:{MASTER[1]} sent nothing for 1.6 s (more than master_timeout_s = 1.5 s)"
    assert core.state is State.ALIVE and core.master is None and core.next_tick is None and core.listen == set()
    assert core.counters["masters_vanished"] == 1 and core.abandoned == reason
    # any master may register now, from any port
    uid = P.uuid_bytes(core.description.uuid)
    out = Driver(core, seq=40).send(P.STC_register, State.ALIVE, uid, OpMode.NRT, 1, 0, source=OTHER)
    assert types(out) == [("RSP_ack", None), ("NTF_state_changed", State.CONFIGURATION)] and core.master == OTHER
