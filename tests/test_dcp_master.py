"""The DCP master (hil_link.dcp.master) against the package's own slave on loopback: lockstep, SRT, errors.

Each test runs a Slave in a thread on 127.0.0.1 (a free port) and always stops it.
"""

import contextlib
import math
import time

import pytest
from comanip.hil_link.dcp import dcpx
from comanip.hil_link.dcp.constants import OpMode, State
from comanip.hil_link.dcp.master import DcpError, DcpTimeout, Master
from comanip.hil_link.dcp.slave import Slave

from tests.dcp_support import dummy_description, dummy_step, free_udp_port


@contextlib.contextmanager
def running_slave(step=dummy_step, desc=None, **kw):
    desc = desc or dummy_description(port=0)
    slave = Slave(desc, step, **kw)
    slave.start()
    try:
        yield slave
    finally:
        slave.close()


def expected(k, u, n, res=1e-4):
    return {"y": 2.0 * u + k, "m": n + 1, "t": k * res}


def test_nrt_lockstep_1000_steps_values_and_counters():
    with running_slave() as slave:
        m = Master(slave.description, timeout_s=2.0)
        with m:
            m.open(OpMode.NRT)
            assert m.state is State.RUNNING and m.input_names == ["u", "n"] and m.output_names == ["y", "m", "t"]
            for k in range(1000):
                u, n = 0.001 * k - 0.25, 3 * k - 7
                assert m.step({"u": u, "n": n}) == expected(k, u, n)
            assert m.close() is True
        assert m.state is State.ALIVE and slave.state is State.ALIVE
        c = m.counters
        assert (c["steps"], c["data_in"], c["data_out"], c["nacks"]) == (1000, 1000, 1000, 0)
        assert sum(c[r] for r in ("wrong_peer", "stale_response", "stale_data", "data_gaps", "bad_length")) == 0
        assert slave.counters["steps"] == 1000 and slave.core.nacks_by_error == {}
        assert "1000 steps" in m.summary() and "dropped: none" in m.summary()


def test_srt_slave_paces_itself_and_the_master_collects_outputs():
    desc = dummy_description(port=0)
    desc.resolutions = [dcpx.Resolution(1, 1000, fixed=True)]
    with running_slave(desc=desc) as slave, Master(desc, timeout_s=2.0) as m:
        m.register(OpMode.SRT)
        m.configure_data(steps=2)
        m.prepare()
        m.configure()
        m.send_inputs({"u": 1.5, "n": 4})
        m.run(0)
        first = m.next_outputs(1.0)
        assert first["m"] == 5 and first["y"] == 3.0 + round(first["t"] / 1e-3)
        m.receive(0.3)
        assert m.outputs_received > 20
        y, mm, t = m.outputs["y"], m.outputs["m"], m.outputs["t"]
        k = round(t / 1e-3)
        assert (y, mm, t) == (3.0 + k, 5, k * 1e-3)
        assert m.period_s == 2e-3 and m.counters["data_gaps"] == 0
        assert m.close() is True
    assert slave.counters["steps"] >= 2 * m.outputs_received  # one output every 2 steps


def test_nack_names_the_pdu_the_state_and_the_error():
    with running_slave() as slave, Master(slave.description, timeout_s=2.0) as m:
        m.register(OpMode.NRT)
        with pytest.raises(DcpError, match=r"refused CFG_time_res \(seq 1; slave state CONFIGURATION\): "
                                           r"RSP_nack INVALID_TIME_RESOLUTION, expects seq 2"):
            m.configure_data(time_res=(1, 1000))
        with pytest.raises(DcpError, match=r"refused STC_do_step|needs a slave RUNNING"):
            m.step({"u": 1.0})


def test_register_refused_for_another_uuid():
    with running_slave() as slave:
        other = dummy_description(port=slave.port)
        other.uuid = "00000000-0000-4000-8000-000000000000"
        with Master(other, timeout_s=2.0) as m:
            with pytest.raises(DcpError, match=r"refused STC_register \(seq 0, state_id ALIVE; .*INVALID_UUID"):
                m.register(OpMode.NRT)
            with pytest.raises(DcpError, match="hard real time"):
                m.register(OpMode.HRT)


def test_no_slave_is_a_timeout_naming_the_pdu_and_state():
    desc = dummy_description(port=free_udp_port())
    with Master(desc, timeout_s=0.3) as m:
        t0 = time.monotonic()
        with pytest.raises(DcpTimeout, match=r"no response to STC_register \(seq 0\) from slave "
                                             r"'comanip_dcp_dummy' at 127.0.0.1:\d+ within the timeout "
                                             r"\(last state notified: ALIVE\)"):
            m.register(OpMode.NRT)
        assert time.monotonic() - t0 < 2.0
    assert m.close() is False or m.state is State.ALIVE


def test_a_slave_that_dies_mid_run_ends_the_step_with_a_timeout_and_close_does_not_raise():
    with running_slave() as slave:
        m = Master(slave.description, timeout_s=0.3)
        m.open(OpMode.NRT)
        m.step({"u": 1.0, "n": 1})
        slave.close()
        t0 = time.monotonic()
        with pytest.raises(DcpTimeout, match=r"STC_do_step \(seq \d+\).*last state notified: RUNNING"):
            m.step({"u": 1.0, "n": 1}, timeout_s=0.2)
        assert time.monotonic() - t0 < 1.0
        assert m.close(wait_s=0.1) is False


def test_a_failing_step_function_is_reported_with_the_slaves_error():
    def step(k, t, dt, inputs):
        if k == 2:
            raise RuntimeError("sensor lost")
        return dummy_step(k, t, dt, inputs)

    with running_slave(step=step) as slave, Master(slave.description, timeout_s=2.0) as m:
        m.open(OpMode.NRT)
        m.step()
        m.step()
        with pytest.raises(DcpError, match=r"went to ERROR_HANDLING after STC_do_step .*"
                                           r"INF_error: PROTOCOL_ERROR_GENERIC"):
            m.step()
        assert "sensor lost" in slave.core.fault
        assert m.close() is True  # ERROR_RESOLVED -> STC_deregister


def test_stop_reset_and_run_again():
    with running_slave() as slave, Master(slave.description, timeout_s=2.0) as m:
        m.open(OpMode.NRT)
        m.step({"u": 1.0, "n": 1})
        m.stop()
        m.reset()
        assert m.state is State.CONFIGURATION and slave.core.k == 0
        m.configure_data()
        m.clear()
        assert slave.core.inputs == {} and m.query_state() is State.CONFIGURATION
        m.configure_data()
        m.prepare()
        m.configure()
        m.run()
        assert m.step({"u": 0.5, "n": 2}) == expected(0, 0.5, 2)
        assert m.query_state() is State.RUNNING
        assert m.close() is True


def test_initialization_outputs_then_run():
    def initialize(inputs):
        return {"y": -inputs["u"], "m": 42}

    with running_slave(initialize=initialize) as slave, Master(slave.description, timeout_s=2.0) as m:
        m.register(OpMode.NRT)
        m.configure_data()
        m.prepare()
        m.configure()
        m.send_inputs({"u": 2.5})
        assert m.initialize() == {"y": -2.5, "m": 42, "t": 0.0}
        m.run()
        assert m.step({"u": 1.0, "n": 0})["y"] == 2.0


def test_master_argument_errors():
    desc = dummy_description(port=None)
    with pytest.raises(DcpError, match="has no Control port"):
        Master(desc)
    desc = dummy_description(port=free_udp_port())
    with pytest.raises(DcpError, match="dcp_id 0"):
        Master(desc, dcp_id=0)
    with pytest.raises(DcpError, match="timeout_s"):
        Master(desc, timeout_s=math.nan)
    with Master(desc) as m, pytest.raises(DcpError, match="needs the slave in CONFIGURATION; it is ALIVE"):
        m.configure_data()
