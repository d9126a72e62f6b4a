"""The HIL bridge over DCP (protocol = 2) and ``comanip target --dcp``: the same results bit for bit as the
in-process controller FMU in non-real time, paced with lateness counted in soft real time, failures named in one
line within the timeout, Ctrl-C at start clean (issue 13 item 4), the bridge's hil_link kept out of the host.

Every test that needs a target starts its own ``comanip target --dcp --port 0`` on 127.0.0.1 and always ends it.
"""

import json
import math
import re
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from comanip.controller import EstimateScaleController
from comanip.controller.interface import CONTROLLER_INPUTS, CONTROLLER_OUTPUTS
from comanip.controller.parameters import controller_params
from comanip.hil_link import comanip_dcp as cd
from comanip.hil_link import comanip_v1 as hp
from comanip.hil_link.dcp import dcpx
from comanip.hil_link.dcp.constants import DataType, OpMode
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions
from comanip.orchestrator.cosim.results import Result
from comanip.orchestrator.hil.process import DcpMasterProcess, free_udp_port
from comanip.orchestrator.system.ssd import read_ssd

from tests.target_process import HIL_REFERENCE_STOP, TargetProcess, comanip_run, kill_target_mid_run

STOP = HIL_REFERENCE_STOP  # s of the paper scenario (the hil_reference fixture's)
H = 1e-4
INPUTS, OUTPUTS = list(CONTROLLER_INPUTS), list(CONTROLLER_OUTPUTS)
DCP = ("--set", "Controller.protocol=2")


@pytest.fixture
def target():
    t = TargetProcess("--dcp")
    try:
        yield t
    finally:
        t.stop()


def _link(target, op_mode=OpMode.NRT, timeout_s=2.0, delay_steps=0, mode=1):
    desc = cd.controller_description(CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, H, target.host, target.port)
    return cd.DcpLink(target.host, target.port, timeout_s, mode, delay_steps, desc, INPUTS, OUTPUTS, op_mode=op_mode)


def _samples(k):
    """Joint samples of a slow, smooth motion near the paper's start pose (q [rad], dq [rad/s])."""
    return math.pi / 6 + 1e-6 * k, 2 * math.pi / 3 - 2e-7 * k, 0.01 + 1e-5 * math.sin(k / 50), -0.002


# ---------------------------------------------------------------------------- the slave description


def test_target_writes_the_dcpx_the_bridge_uses(tmp_path, fmus):
    path = tmp_path / "controller.dcpx"
    with TargetProcess("--dcp", "--write-dcpx", str(path)) as t:
        assert t.wait_for(r"^dcpx: (.+)$").group(1) == str(path)
    written = dcpx.read(path)  # and our semantic check passes (the XSD: tests/test_dcp_interop.py)
    builtin = cd.controller_description(CONTROLLER_INPUTS, CONTROLLER_OUTPUTS, H, "127.0.0.1", t.port)
    assert dcpx.to_xml(written) == dcpx.to_xml(builtin) == path.read_bytes()
    assert written.uuid == cd.SLAVE_UUID and written.control_port == t.port and t.port in written.io_ports
    assert written.soft_real_time and written.non_real_time == dcpx.NonRealTime(1, True)
    assert not written.hard_real_time
    assert [(r.numerator, r.denominator, r.fixed) for r in written.resolutions] == [(1, 10000, True)]
    by = {c: [(v.name, v.data_type, v.type_attributes.get("unit")) for v in written.of(c)]
          for c in ("Input", "Output", "Parameter")}
    assert by["Input"] == [(n, DataType.float64, u) for n, (u, _) in CONTROLLER_INPUTS.items()] + \
        [("t", DataType.float64, "s")]
    assert by["Output"] == [(n, DataType.float64, u) for n, (u, _) in CONTROLLER_OUTPUTS.items()]
    assert by["Parameter"] == [("mode", DataType.int32, None), ("delay_steps", DataType.int32, None),
                               ("t_start", DataType.float64, "s")]
    # the dcpx's units are the FMUs' (same SI base-unit exponents)
    from fmpy import read_model_description

    md = read_model_description(str(fmus["ComanipController"]))
    fmu_units = {u.name: {k: getattr(u.baseUnit, k) for k in ("kg", "m", "s", "rad") if getattr(u.baseUnit, k)}
                 for u in md.unitDefinitions if u.baseUnit is not None}
    units = written.other_elements["UnitDefinitions"]
    dcpx_units = {u.get("name"): {k: int(v) for k, v in (u.find("BaseUnit").attrib if u.find("BaseUnit")
                                                          is not None else {}).items()} for u in units}
    assert dcpx_units == {n: fmu_units.get(n, {}) for n in dcpx_units} and "N.m" in dcpx_units


def test_write_dcpx_into_a_missing_folder_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "comanip", "target", "--dcp", "--port", "0", "--write-dcpx",
                        str(tmp_path / "no" / "c.dcpx")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert f"--write-dcpx {tmp_path / 'no' / 'c.dcpx'}: cannot write: No such file or directory" in r.stderr
    r = subprocess.run([sys.executable, "-m", "comanip", "target", "--write-dcpx", "x.dcpx"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--write-dcpx: only with --dcp" in r.stderr


# ---------------------------------------------------------------------------- non-real time


def test_run_hil_over_dcp_equals_the_in_process_controller_bit_for_bit(hil_reference, target, tmp_path):
    proc = comanip_run("--hil", "--stop-time", str(STOP), "--no-plots", "--out", str(tmp_path),
                       "--set", f"Controller.port={target.port}", *DCP)
    assert proc.returncode == 0, proc.stderr
    for mode in ("es", "baseline"):
        a, b = Result.from_csv(tmp_path / f"{mode}.csv"), Result.from_csv(hil_reference / f"{mode}.csv")
        assert a.names == b.names and a.data.shape == b.data.shape
        for i, name in enumerate(a.names):
            assert np.array_equal(a.data[:, i], b.data[:, i]), (mode, name)
    got, want = (json.loads((d / "metrics.json").read_text()) for d in (tmp_path, hil_reference))
    timing = ("wall_time_s", "real_time_factor")
    for mode in ("es", "baseline"):  # (metrics.json's "provenance" differs between any two runs)
        assert {k: v for k, v in got[mode].items() if k not in timing} == \
               {k: v for k, v in want[mode].items() if k not in timing}
    # comanip run tells the bridge its delay (Gauss-Seidel, the controller before the plant: 0), as with v1
    assert target.wait_for(r"NRT, mode 0, delay_steps 0, t_start 0\.0 s")
    assert target.wait_for(rf"ended after {round(STOP / 1e-4)} steps")


def test_link_outputs_are_the_controllers_and_the_host_time_is_checked(target):
    link = _link(target, delay_steps=2, mode=1)
    ref = EstimateScaleController(controller_params({"delay_steps": 2}), t_start=0.0)
    try:
        info = link.start(0.0)
        assert info == {"op_mode": "NRT", "h": H, "mode": 1, "delay_steps": 2, "t_start": 0.0}
        for k in range(300):
            q = _samples(k)
            assert link.step(k, k * H, H, *q) == tuple(float(v) for v in ref.step(k * H, *q)), k
        with pytest.raises(hp.LinkError, match=r"^DCP step k = 300 \(t = 0\.0301 s\): slave 'comanip_controller' at "
                                               r"127\.0\.0\.1:\d+ went to ERROR_HANDLING after STC_do_step"):
            link.step(300, 0.0301, H, *_samples(300))
        assert link.stop() is True  # deregistered from ERROR_RESOLVED
    finally:
        link.close()
    assert target.wait_for(r"step k = 300 refused: host time t = 0\.0301 s is not t_start \+ k h = 0\.03\d* s "
                           r"\(k = 300\)")
    assert target.wait_for(r"ended after 300 steps")


def test_a_controller_fault_ends_the_step_and_the_target_names_it(target):
    link = _link(target)
    try:
        link.start(0.0)
        link.step(0, 0.0, H, *_samples(0))
        with pytest.raises(hp.LinkError, match=r"step k = 1 .*ERROR_HANDLING after STC_do_step .*INF_error: "
                                               r"PROTOCOL_ERROR_GENERIC"):
            link.step(1, H, H, 0.5, 0.5, 0.0, 0.0)  # theta2 = theta1: the arm is stretched, J singular
        link.stop()
    finally:
        link.close()
    assert target.wait_for(r"step k = 1 at t = 0\.0001 s failed: Jacobian J\(q\) is singular")
    # the slave is usable again
    link = _link(target)
    try:
        link.start(0.0)
        assert link.step(0, 0.0, H, *_samples(0))[6] == 0.0
        assert link.stop() is True
    finally:
        link.close()


def test_the_dcp_target_refuses_a_start_time_that_cannot_tell_its_steps_apart(target):
    link = _link(target)
    try:
        with pytest.raises(hp.LinkError, match="ERROR"):
            link.start(1e308)
    finally:
        link.close()
    assert target.wait_for(r"configuration refused: t_start = 1e\+308 s is out of range: allowed \|t_start\| <= ")


MASTER_TIMEOUT_S = 1.0

def test_a_killed_master_is_noticed_and_a_new_one_from_the_same_port_is_served():
    """issue 24, item 14: SIGKILL the master mid-run; the target ends its session within --master-timeout and
    takes a new master from the same fixed port (before: refused with INVALID_SEQUENCE_ID until restarted)."""
    target = TargetProcess("--dcp", "--master-timeout", str(MASTER_TIMEOUT_S))
    masters = []
    try:
        assert target.wait_for(r"a master that sends nothing for 1 s is gone")
        port = free_udp_port()
        masters.append(DcpMasterProcess(target, port))
        assert masters[0].wait_stepping()
        mark = target.mark()
        killed = masters[0].kill()
        line = target.wait_for(r"ended: master vanished \(the master 127\.0\.0\.1:\d+ sent nothing for [\d.]+ s "
                               r"\(more than master_timeout_s = 1 s\)\); back to ALIVE after \d+ steps",
                               10, since=mark)
        detected = time.monotonic() - killed
        print(f"kill -> the target noticed: {detected:.3f} s (--master-timeout {MASTER_TIMEOUT_S:g} s); {line.string}")
        assert MASTER_TIMEOUT_S <= detected < MASTER_TIMEOUT_S + 2.0
        masters.append(DcpMasterProcess(target, port, 200))  # the same port
        status, out, err = masters[1].finish()
        assert status == 0 and out.split() == ["stepping", "stopped"], err
    finally:
        for m in masters:
            m.kill()
        target.stop()
    assert target.counters()["masters_vanished"] == 1 and target.counters()["steps"] >= 300


def test_a_master_started_again_on_its_port_is_served_at_once():
    target = TargetProcess("--dcp")  # the default timeout (10 s): the new master does not wait for it
    masters = []
    try:
        port = free_udp_port()
        masters.append(DcpMasterProcess(target, port))
        assert masters[0].wait_stepping()
        started = masters[0].kill()
        masters.append(DcpMasterProcess(target, port, 200))
        status, out, err = masters[1].finish()
        assert status == 0 and out.split() == ["stepping", "stopped"], err
        assert time.monotonic() - started < 9.0
        assert target.wait_for(r"ended: its master registered again \(started again on the same port\)")
    finally:
        for m in masters:
            m.kill()
        target.stop()
    assert target.counters()["reregisters"] == 1


def test_a_live_master_is_not_taken_over(target):
    """issue 24, item 15: one STC_register with the slave's UUID from another local socket no longer ends a live
    session: it is refused, and the master steps on with its sequence ids undisturbed."""
    from comanip.hil_link.dcp import pdu as P
    from comanip.hil_link.dcp.constants import Error, State

    first = _link(target)
    stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        first.start(0.0)
        for k in range(10):
            first.step(k, k * H, H, *_samples(k))
        uid = P.uuid_bytes(first.description.uuid)
        for seq in (0, first.master.seq):  # any sequence id, also the one the master sends next
            stray.sendto(P.encode(P.STC_register(seq, 1, State.ALIVE, uid, OpMode.NRT, 1, 0)),
                         (target.host, target.port))
            stray.settimeout(5.0)
            reply = P.decode(stray.recv(2048))
            assert reply.type_id.name == "RSP_nack"
            assert reply.error_code == Error.PROTOCOL_ERROR_PDU_NOT_ALLOWED_IN_THIS_STATE
        for k in range(10, 20):
            first.step(k, k * H, H, *_samples(k))
        assert first.stop() is True
    finally:
        stray.close()
        first.close()
    target.stop()
    c = target.counters()
    assert c["takeovers"] == 0 and c["takeovers_refused"] == 2 and c["steps"] == 20


def test_dcp_target_killed_mid_run_stops_within_the_timeout_with_a_partial_result(hil_reference, tmp_path):
    timeout_s = 0.5
    target = TargetProcess("--dcp")
    returncode, err, elapsed = kill_target_mid_run(target, tmp_path, timeout_s, r"first step at t = 0\.0 s", *DCP)
    print(f"kill -> run ended: {elapsed:.3f} s (timeout_s = {timeout_s} s)")
    assert returncode == 1
    assert elapsed < timeout_s + 2.0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    m = re.search(r"DCP step k = (\d+) \(t = ([\d.e-]+) s\), timeout_s = 0\.5 s: no (response to|state) .* from "
                  r"slave 'comanip_controller' at 127\.0\.0\.1:(\d+) within the timeout", lines[0])
    assert m, lines[0]
    k, t, port = int(m.group(1)), float(m.group(2)), int(m.group(4))
    assert port == target.port and t == pytest.approx(k * H)
    partial = tmp_path / "es.partial.csv"
    assert not (tmp_path / "es.csv").exists() and str(partial) in lines[0]
    got = Result.from_csv(partial)
    assert len(got) == k + 1
    ref = Result.from_csv(hil_reference / "es.csv")
    n = min(k, len(ref))
    assert np.array_equal(got.data[:n], ref.data[:n])  # every completed step, bit for bit


# ---------------------------------------------------------------------------- soft real time


def test_soft_real_time_is_paced_by_the_slaves_clock_and_lateness_is_counted(target):
    n = 1000
    link = _link(target, op_mode=OpMode.SRT)
    try:
        t0 = time.monotonic()
        link.start(0.0)
        for k in range(n):
            out = link.step(k, k * H, H, *_samples(k))
            assert len(out) == 7 and out[6] in (0.0, 1.0)
        wall = time.monotonic() - t0
        m = link.master
        taken_first = m.output_seq - link.skipped - (n - 1)  # sequence id of the first output taken
        summary, late, seen = link.summary(), m.counters["late_outputs"], m.output_seq
        assert link.stop() is True  # (outputs still come in meanwhile)
    finally:
        link.close()
    print(summary, f"wall {wall:.3f} s")
    # the n-th output cannot come before (n - 1) h after the slave's first step: the host is paced
    assert wall >= (n - 1) * H
    assert link.steps == n and taken_first >= 0 and m.counters["data_in"] >= n
    assert f"{late} outputs late" in summary and f"{link.skipped} outputs skipped" in summary
    line = target.wait_for(r"session from .* ended after (\d+) steps \(soft real time: (\d+) steps late by more "
                           r"than h/2, max [\d.]+ ms; (\d+) stale inputs\)")
    steps, late, stale = (int(x) for x in line.groups())
    assert steps >= n and late <= steps and stale <= steps
    assert steps >= seen + 1  # every output the master took is a step the slave counted


def test_soft_real_time_run_through_the_bridge_reports_lateness(target):
    # Mode 0 (compensation only): our co-simulation is slower than real time, so the slave's clock runs ahead of
    # the host's (stale inputs); the estimator (mode 1) then diverges within tenths of a second under load.
    system = read_ssd(SSP_DIR / "comanip-hil.ssd")
    params = {"Controller.port": target.port, "Controller.protocol": 2, "Controller.dcp_op_mode": 1,
              "Controller.mode": 0}
    with CoSimulation(system, MasterOptions(stop_time=0.1, parameters=params)) as sim:
        result = sim.run()
    logged = [(status, text) for name, status, text, _ in sim.log if name == "Controller" and "counters=" in text]
    assert len(logged) == 1, sim.log
    status, text = logged[0]
    m = re.search(r"DCP SRT link to 'comanip_controller' .*: 1000 steps, .*soft real time: (\d+) outputs late "
                  r"\(max [\d.]+ ms\), (\d+) steps behind the slave's clock, (\d+) outputs skipped", text)
    assert m, text
    late, behind, skipped = (int(x) for x in m.groups())
    assert status == (0 if late == behind == skipped == 0 else 1)  # fmi2Warning when anything was late
    assert result.info["steps"] == 1000 and np.isfinite(result.data).all()
    assert target.wait_for(r"SRT, mode 0, delay_steps 0") and target.wait_for(r"soft real time: \d+ steps late")


# ---------------------------------------------------------------------------- refusals


@pytest.mark.parametrize("assignment, words", [
    # comanip run checks the bridge's declared ranges before it starts (the bridge itself refuses the same values
    # with its own message in other hosts: test_the_bridge_refuses_bad_dcp_parameters_itself)
    ("Controller.protocol=3", "Controller.protocol = 3 is out of range: allowed an integer in [1, 2]"),
    ("Controller.dcp_op_mode=0", "Controller.dcp_op_mode = 0 is out of range: allowed an integer in [1, 2]"),
    ("Controller.timeout_s=100", "Controller.timeout_s = 100 is out of range: allowed [0, 60]"),
    ("Controller.delay_steps=9", "Controller.delay_steps = 9 is out of range: allowed an integer in [0, 4]"),
    ("Controller.dcpx=no-such.dcpx", "parameter dcpx = 'no-such.dcpx': no-such.dcpx: cannot read: No such file"),
])
def test_bad_dcp_parameters_are_one_line_errors(fmus, tmp_path, assignment, words):
    proc = comanip_run("--hil", "--mode", "es", "--stop-time", "0.01", "--no-plots", "--out", str(tmp_path), *DCP,
                       "--set", assignment, timeout=120)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "es.csv").exists()


@pytest.mark.parametrize("name, value, words", [
    ("protocol", 3, "parameter protocol = 3 is out of range: allowed 1 (comanip HIL protocol v1) or 2 (DCP 1.0)"),
    ("dcp_op_mode", 0, "parameter dcp_op_mode = 0 is out of range: allowed 2 (non-real time) or 1 (soft real time)"),
    ("timeout_s", 100.0, "parameter timeout_s = 100.0 is out of range: allowed in (0, 60] (seconds)"),
])
def test_the_bridge_refuses_bad_dcp_parameters_itself(fmus, name, value, words):
    """A host that does not check the declared ranges (fmpy FMU2Slave): fmi2Error with the bridge's message."""
    from comanip.orchestrator.cosim import master
    from fmpy.fmi1 import FMICallException

    from tests.fmu_driver import Driven

    params = {"protocol": 2, name: value} if name != "protocol" else {name: value}
    with pytest.raises(FMICallException, match="status 3"):
        Driven(fmus["ComanipBridge"], f"bridge_{name}", parameters=params)
    # the failed instance's messages, in the log sink its callbacks fed (tests/fmu_driver.Driven)
    errors = [m for (instance, log) in master._LOG_SINKS.values() if instance == f"bridge_{name}"
              for m in log if m.status == 3]
    assert any(words in m.text and m.category == "comanip.parameter" for m in errors), errors


def test_a_dcpx_without_the_controllers_variables_is_refused_naming_it(tmp_path, fmus):
    from tests.dcp_support import dummy_description

    path = dcpx.write(dummy_description(port=4711), tmp_path / "dummy.dcpx")
    proc = comanip_run("--hil", "--mode", "es", "--stop-time", "0.01", "--no-plots", "--out", str(tmp_path), *DCP,
                       "--set", f"Controller.dcpx={path}", timeout=120)
    assert proc.returncode != 0 and proc.stderr.count("\n") == 1
    assert "slave description 'comanip_dcp_dummy' has no variable 'q1' (it needs the Inputs q1, q2, dq1, dq2" \
           in proc.stderr


def test_no_slave_fails_at_initialisation_naming_it(fmus):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    system = read_ssd(SSP_DIR / "comanip-hil.ssd")
    options = MasterOptions(stop_time=0.01, parameters={"Controller.port": port, "Controller.timeout_s": 0.2,
                                                        "Controller.protocol": 2})
    from comanip.orchestrator.cosim.master import SimulationError

    with pytest.raises(SimulationError, match=rf"Controller: fmi2ExitInitializationMode failed: Controller: DCP NRT "
                                              rf"start, timeout_s = 0\.2 s: no response to STC_register \(seq 0\) "
                                              rf"from slave 'comanip_controller' at 127\.0\.0\.1:{port}"):
        CoSimulation(system, options)


# ---------------------------------------------------------------------------- Ctrl-C (issue 13 item 4)


@pytest.mark.parametrize("protocol, runs", [(1, 2), (2, 3)])
def test_ctrl_c_while_the_bridge_waits_at_start_is_one_clean_line(fmus, protocol, runs):
    """comanip run stops at once (the bridge's wait is interruptible: orchestrator/session/stops.py), one line, 130 —
    every time: a Ctrl-C between the DCP master's send and its wait used to wait for timeout_s (issue 24, item
    16).  benchmarks/ctrl_c_at_start.py (which this runs a few times) says what a clean run is."""
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "ctrl_c_at_start.py"
    out = subprocess.run([sys.executable, str(script), "--runs", str(runs), "--protocol", str(protocol)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0 and f"clean: {runs} of {runs}" in out.stdout, out.stdout + out.stderr


# ---------------------------------------------------------------------------- the bridge's hil_link stays its own


def test_the_bridge_keeps_its_copy_of_comanip_out_of_the_hosts(fmus, tmp_path):
    """A host with a package of its own named comanip keeps it: the bridge imports its copy (hil_link) under a
    name of its own, which two instances of the same FMU share, and puts no folder of it on sys.path."""
    fake = tmp_path / "host" / "comanip"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("WHO = 'the host'\n")
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(tmp_path / 'host')!r})
        import comanip
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        d = extract({str(fmus['ComanipBridge'])!r})
        md = read_model_description(d)
        before = set(sys.modules)
        fmus = [FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="ComanipBridge", instanceName=n)
                for n in ("a", "b")]
        for fmu in fmus:
            fmu.instantiate()
        new = sorted(k for k in set(sys.modules) - before if "hil_link" in k or k.startswith("comanip"))
        tops = sorted({{k.split(".")[0] for k in new}})
        private = [p for p in sys.path if "comanip_private" in p]  # (pythonfmu itself adds resources/)
        print("RESULT", sys.modules["comanip"].WHO, tops, any(k.endswith(".hil_link.comanip_v1") for k in new),
              private)
        for fmu in fmus:
            fmu.freeInstance()
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    m = re.search(r"RESULT the host \['(_comanip_private_[0-9a-f]{16})'\] True \[\]", r.stdout)
    assert m, r.stdout + r.stderr


def test_a_target_with_another_step_is_driven_through_the_dcpx_it_wrote(fmus, tmp_path):
    """--ssv Controller.h = 2e-4: the dcpx says 1/5000 s; the bridge given that file equals the controller FMU."""
    from comanip.orchestrator.cosim.master import SimulationError
    from comanip.orchestrator.system.ssv import write_ssv

    ssv = write_ssv(tmp_path / "h.ssv", {"Controller.h": 2e-4})
    path = tmp_path / "h.dcpx"
    base = MasterOptions(stop_time=0.1, step_size=2e-4, parameters={"Controller.h": 2e-4})
    with CoSimulation(read_ssd(SSP_DIR / "comanip.ssd"), base) as sim:
        want = sim.run()
    with TargetProcess("--dcp", "--ssv", str(ssv), "--write-dcpx", str(path)) as t:
        assert [(r.numerator, r.denominator) for r in dcpx.read(path).resolutions] == [(1, 5000)]
        params = {"Controller.port": t.port, "Controller.protocol": 2, "Controller.dcpx": str(path)}
        with CoSimulation(read_ssd(SSP_DIR / "comanip-hil.ssd"),
                          MasterOptions(stop_time=0.1, step_size=2e-4, parameters=params)) as sim:
            got = sim.run()
        assert got.names == want.names and np.array_equal(got.data, want.data)
        # the built-in description (h = 1e-4 s) does not fit this target: refused, named
        params.pop("Controller.dcpx")
        with pytest.raises(SimulationError, match=r"DCP NRT start: slave 'comanip_controller' at 127\.0\.0\.1:\d+ "
                                                  r"refused CFG_time_res .*RSP_nack INVALID_TIME_RESOLUTION"):
            CoSimulation(read_ssd(SSP_DIR / "comanip-hil.ssd"),
                         MasterOptions(stop_time=0.1, step_size=2e-4, parameters=params))
    assert "parameters: paper scenario + 1 Controller.* values from" in t.output
