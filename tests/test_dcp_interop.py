"""hil_link.dcp against DCPLib, the reference implementation of DCP (snapshot 39e16f0), on loopback.

* our master drives DCPLib's example slaves: ``dcpslave`` (soft real time, y = sin(step + a)) and
  ``struc_param_slave`` (non-real time, y[i] = a[i] + 1, the vector length a structural parameter);
* DCPLib's unmodified example master ``dcpmaster`` drives our slave configured with that example
  slave's description;
* a test master written on DCPLib's master API (tests/native/dcp/dcp_test_master.cpp) drives our
  generic slave through its whole life cycle for 1,000 NRT steps;
* refused and malformed PDUs get the same answers from DCPLib's slave and ours;
* our dcpx files pass DCP's XSD (the one DCPLib ships) and DCPLib's reader.

DCPLib is built once into the pytest cache (tests/dcp_support.py); without it, or without its
Debian packages, these tests skip with the reason (fail with COMANIP_REQUIRE_OPTIONAL=1).  Every
process a test starts is ended by its pid; DCPLib's examples use the fixed ports 127.0.0.1:8080/8081,
so those tests take a machine-wide lock.
"""

import math
import shutil
import subprocess
import time

import pytest
from comanip.hil_link.dcp import dcpx
from comanip.hil_link.dcp.constants import OpMode, State
from comanip.hil_link.dcp.master import Master
from comanip.hil_link.dcp.slave import Slave
from comanip.orchestrator.hil.dcpx_schema import validate_xsd

from tests import dcp_support as S


@pytest.fixture(scope="session")
def dcp_cache(request, tmp_path_factory):
    """The pytest cache (``.pytest_cache``), or the session's temporary folder under -p no:cacheprovider."""
    cache = getattr(request.config, "cache", None)
    if cache is not None:
        return cache

    class _Cache:
        @staticmethod
        def mkdir(name):
            return tmp_path_factory.mktemp(name)

    return _Cache()


@pytest.fixture(scope="session")
def dcplib(dcp_cache):
    return S.dcplib_build(dcp_cache)


@pytest.fixture(scope="session")
def xsd(dcplib, tmp_path_factory):
    return S.xsd_dir(dcplib, tmp_path_factory)


def example(dcplib, name):
    return dcplib / "src" / S.SNAPSHOT / "example" / name


# ---------------------------------------------------------------------------- descriptions


def test_dcpx_files_pass_dcps_xsd_and_dcplibs_examples_read_back_unchanged(dcplib, xsd, tmp_path):
    for desc in (S.dummy_description(port=4711), S.example_like_description(port=4712)):
        assert validate_xsd(dcpx.to_xml(desc), xsd) == []
    good = dcpx.to_xml(S.dummy_description(port=4711))
    assert any("dcpMajorVersion" in p for p in validate_xsd(good.replace(b'MajorVersion="1"', b'MajorVersion="x"'),
                                                                  xsd))
    assert any("Inlet" in p for p in validate_xsd(good.replace(b"Input>", b"Inlet>"), xsd))
    assert validate_xsd(good.replace(b"</Variables>", b""), xsd)[0].startswith("not well-formed XML")
    files = sorted(example(dcplib, "").glob("*/*-Slave-Description.xml"))
    assert len(files) >= 3
    for f in files:
        assert validate_xsd(f, xsd) == [], f
        desc = dcpx.read(f)
        again = dcpx.to_xml(desc)
        assert validate_xsd(again, xsd) == [], f
        assert dcpx.read(again) == desc, f


# ---------------------------------------------------------------------------- our master, DCPLib's slaves


def test_our_master_drives_dcplibs_soft_real_time_slave(dcplib, tmp_path):
    desc = dcpx.read(example(dcplib, "master") / "Example-Slave-Description.xml")
    with S.example_ports(), S.process([dcplib / "build" / "slave" / "dcpslave"], tmp_path, tmp_path / "slave.log") as p:
        assert S.wait_udp_bound(8080), "dcpslave did not open 127.0.0.1:8080"
        seen = []
        with Master(desc, timeout_s=3.0) as m:
            take = m._take_data

            def record(pdu):
                take(pdu)
                seen.append((m.output_seq, m.outputs["y"]))

            m._take_data = record
            m.register(OpMode.SRT)
            m.configure_data()  # a -> data id 1 on the slave's control port, y -> data id 2 to us
            m.prepare()
            m.configure()
            m.send_inputs({"a": 0.25})
            m.run(0)
            m.receive(0.5)
            m.send_inputs({"a": 0.5})
            m.receive(0.5)
            assert m.close() is True
        assert p.poll() is None, "dcpslave ended by itself"
    # dcpslave: y = sin(currentStep + a) with currentStep = the steps done before; one output per step
    a_of = []
    for seq, y in seen:
        a_of.append(0.25 if y == math.sin(seq + 0.25) else 0.5 if y == math.sin(seq + 0.5) else None)
    assert None not in a_of, seen[:5]
    switch = a_of.index(0.5)
    assert set(a_of[:switch]) == {0.25} and set(a_of[switch:]) == {0.5}
    assert len(seen) > 50 and m.counters["data_gaps"] == 0  # 1/100 s steps for about 1 s


def test_our_master_drives_dcplibs_structural_parameter_slave_in_nrt(dcplib, tmp_path):
    desc = dcpx.read(example(dcplib, "struc_param_master") / "StrucParam-Slave-Description.xml")
    assert desc.variable("dim").start == (8,)  # 8 here; the slave's own default is 2
    exe = dcplib / "build" / "struc_param_slave" / "struc_param_slave"
    with S.example_ports(), S.process([exe], tmp_path, tmp_path / "slave.log"):  # it writes a dcpx into its cwd
        assert S.wait_udp_bound(8080), "struc_param_slave did not open 127.0.0.1:8080"
        with Master(desc, timeout_s=3.0) as m:
            m.open(OpMode.NRT)  # sends CFG_parameter dim = 8: a and y have 8 elements
            assert m.params == {3: 8} and m.inputs["a"] == (0.0,) * 8
            for k in range(200):
                a = tuple(0.5 * k - i for i in range(8))
                assert m.step({"a": a})["y"] == tuple(x + 1 for x in a), k
            assert m.close() is True
    assert m.counters["nacks"] == 0 and m.counters["steps"] == 200


# ---------------------------------------------------------------------------- DCPLib's masters, our slave


def test_dcplibs_example_master_drives_our_slave(dcplib, tmp_path):
    src = example(dcplib, "master") / "Example-Slave-Description.xml"
    shutil.copy(src, tmp_path / src.name)  # dcpmaster reads it from its working folder
    desc = dcpx.read(src)
    log = []

    def step(k, t, dt, inputs):  # the example slave's model
        y = math.sin(k + inputs["a"])
        log.append((k, inputs["a"], y))
        return {"y": y}

    with S.example_ports():
        with Slave(desc, step) as slave:  # 127.0.0.1:8080, from the description
            slave.start(until=lambda core: core.state is State.ALIVE and core.counters["steps"] > 0)
            t0 = time.monotonic()
            r = subprocess.run([str(dcplib / "build" / "master" / "dcpmaster")], cwd=tmp_path, capture_output=True,
                               text=True, timeout=60)
            elapsed = time.monotonic() - t0
            slave.stop()
    assert r.returncode == 0, r.stdout[-2000:]
    assert "Deregister Slaves" in r.stdout and "Error" not in r.stdout.replace("ERROR_", "")
    assert slave.state is State.ALIVE and slave.core.nacks_by_error == {}
    # dcpmaster wires y back into a (both on the slave's control port) and runs 5 s + 2 s at 1/100 s
    assert len(log) > 300, (len(log), elapsed)
    outputs = [y for _, _, y in log]
    assert all(a in outputs[:i] for i, (_, a, _) in enumerate(log) if i), "an input that is no earlier output"
    # each step sees the previous step's output, unless it was caught up right after a late one
    stale = [i for i in range(1, len(log)) if log[i][1] != log[i - 1][2]]
    assert len(stale) <= slave.counters["late_steps"], (stale[:10], slave.summary())
    assert slave.counters["data_in"] >= len(log) - 2 and slave.counters["data_out"] == len(log)


def test_a_master_on_dcplibs_api_drives_our_slave_through_its_life_cycle(dcplib, dcp_cache, tmp_path):
    exe = S.build_test_master(dcplib, dcp_cache)
    desc = S.dummy_description(port=0)
    with Slave(desc, S.dummy_step) as slave:
        path = dcpx.write(desc, tmp_path / "dummy.dcpx")  # the port the slave got
        slave.start()
        r = subprocess.run([str(exe), str(path), str(S.free_udp_port()), "1000"], cwd=tmp_path, capture_output=True,
                           text=True, timeout=120)
        slave.stop()
    ok = [line for line in r.stdout.splitlines() if line.startswith(("OK", "FAIL"))]
    assert r.returncode == 0 and ok == ["OK steps=1000 outputs=1000 notifications=4011"], (ok, r.stdout[-2000:])
    c = slave.counters
    assert slave.state is State.ALIVE and c["steps"] == 1000 and c["data_in"] == 1000 and c["data_out"] == 1000
    assert slave.core.nacks_by_error == {} and sum(c[r] for r in ("wrong_receiver", "bad_length", "short")) == 0


# ---------------------------------------------------------------------------- malformed PDUs


def test_refused_and_malformed_pdus_get_the_same_answers_from_dcplib_and_from_us(dcplib, tmp_path):
    desc = dcpx.read(example(dcplib, "master") / "Example-Slave-Description.xml")
    with S.example_ports(), S.process([dcplib / "build" / "slave" / "dcpslave"], tmp_path, tmp_path / "slave.log") as p:
        assert S.wait_udp_bound(8080), "dcpslave did not open 127.0.0.1:8080"
        cases = S.probe_cases(desc.uuid, OpMode.SRT, 8080)
        theirs = S.run_probe(("127.0.0.1", 8080), cases)
        assert p.poll() is None, "dcpslave ended during the probe: " + (tmp_path / "slave.log").read_text()[-500:]
    with Slave(desc, lambda k, t, dt, u: {}, port=0) as slave:
        slave.start()
        cases = S.probe_cases(desc.uuid, OpMode.SRT, slave.port)
        ours = S.run_probe(("127.0.0.1", slave.port), cases)
        slave.stop()
    measured = [(label, answers) for label, _, answers in cases]
    assert theirs == measured
    assert ours == measured
    c = slave.counters
    assert (c["wrong_receiver"], c["unknown_data_id"], c["oversized"], c["bad_length"]) == (1, 1, 1, 4)
    assert slave.core.nacks_by_error["INVALID_SEQUENCE_ID"] == 3 and sum(slave.core.nacks_by_error.values()) == 25


# ---------------------------------------------------------------------------- comanip target --dcp


def test_a_master_on_dcplibs_api_drives_comanip_target_dcp_and_gets_the_in_process_controllers_outputs(
        dcplib, dcp_cache, xsd, tmp_path):
    """1,000 NRT steps of the paper scenario's samples; every output bit for bit the in-process controller's."""
    import numpy as np
    from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop

    from tests.target_process import TargetProcess

    exe = S.build_test_master(dcplib, dcp_cache, "dcp_controller_master")
    ref = simulate_closed_loop(stop_time=0.1)  # Gauss-Seidel: delay_steps 0; row k = samples at t_k, outputs
    n = 1000
    col = {name: i for i, name in enumerate(ref.names)}
    inputs = np.column_stack([ref.data[:n, col[f"Plant.{v}"]] for v in ("q1", "q2", "dq1", "dq2")]
                             + [ref.data[:n, col["time"]]])
    want = np.column_stack([ref.data[:n, col[f"Controller.{v}"]] for v in ("tau1", "tau2", "F_hat_x", "F_hat_y",
                                                                           "F_R_x", "F_R_y", "phase")])
    assert want[:, 6].sum() > 100 and np.abs(want[:, 2]).max() > 10  # both phases, a real estimate
    (tmp_path / "in.bin").write_bytes(inputs.astype("<f8").tobytes())
    dcpx_file = tmp_path / "controller.dcpx"
    with TargetProcess("--dcp", "--write-dcpx", str(dcpx_file)) as target:
        assert validate_xsd(dcpx_file, xsd) == []
        r = subprocess.run([str(exe), str(dcpx_file), str(S.free_udp_port()), str(tmp_path / "in.bin"),
                            str(tmp_path / "out.bin"), "1", "0"], cwd=tmp_path, capture_output=True, text=True,
                           timeout=120)
        target.wait_for(r"ended after 1000 steps")
    ok = [line for line in r.stdout.splitlines() if line.startswith(("OK", "FAIL"))]
    # 8 state changes to RUNNING, 4 per step (COMPUTING, COMPUTED, SENDING_D, RUNNING), 3 to ALIVE
    assert r.returncode == 0 and ok == [f"OK steps={n} outputs={n} notifications={11 + 4 * n}"], (ok, r.stdout[-2000:])
    got = np.frombuffer((tmp_path / "out.bin").read_bytes(), dtype="<f8").reshape(n, 7)
    assert got.tobytes() == want.astype("<f8").tobytes()  # bit for bit, signed zeros included
    assert "session from 127.0.0.1" in target.output and "NRT, mode 1, delay_steps 0, t_start 0.0 s" in target.output
    counters = target.counters()
    assert counters["steps"] == n and counters["nacks"] == 0 and counters["data_in"] == n
