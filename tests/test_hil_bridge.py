"""The HIL bridge in the co-simulation: same interface as the controller FMU, same results bit for bit,
a dead target ends the run within the timeout with a partial result, junk at both ends changes nothing.

Every test that needs a target starts its own ``comanip target --port 0`` on 127.0.0.1 and always ends it.
"""

import json
import re
import socket
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from comanip.hil_link import comanip_v1 as hp
from comanip.orchestrator import SSP_DIR
from comanip.orchestrator.cosim.master import CoSimulation, MasterOptions, SimulationError
from comanip.orchestrator.cosim.results import Result
from comanip.orchestrator.hil.system import hil_parameters, write_hil_ssp
from comanip.orchestrator.system.ssd import read_ssd
from comanip.orchestrator.system.ssv import read_ssv
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from tests.target_process import HIL_REFERENCE_STOP, TargetProcess, comanip_run, kill_target_mid_run

STOP = HIL_REFERENCE_STOP  # s of the paper scenario (the hil_reference fixture's)


@pytest.fixture
def target():
    t = TargetProcess()
    try:
        yield t
    finally:
        t.stop()


def _assert_identical(a, b, rows=None):
    assert a.names == b.names
    n = rows if rows is not None else len(b)
    assert rows is not None or a.data.shape == b.data.shape
    for i, name in enumerate(a.names):
        assert np.array_equal(a.data[:n, i], b.data[:n, i]), name


# ---------------------------------------------------------------------------- interface and system description


def _variables(path):
    return {v.name: v for v in read_model_description(str(path)).modelVariables}


def test_bridge_has_the_controller_interface(fmus):
    assert validate_fmu(str(fmus["ComanipBridge"])) == []
    bridge, ctrl = _variables(fmus["ComanipBridge"]), _variables(fmus["ComanipController"])

    def face(vs):
        return [(v.name, v.type, v.unit, v.causality, v.variability, v.initial, v.description)
                for v in vs.values() if v.causality in ("input", "output")]

    assert face(bridge) == face(ctrl)
    params = {n: (v.type, v.start, v.unit) for n, v in bridge.items() if v.causality == "parameter"}
    assert params == {"host": ("String", "127.0.0.1", None), "port": ("Integer", str(hp.DEFAULT_PORT), None),
                      "timeout_s": ("Real", "1.0", "s"), "mode": ("Integer", "1", None),
                      "delay_steps": ("Integer", "1", None), "protocol": ("Integer", "1", None),
                      "dcp_op_mode": ("Integer", "2", None), "dcpx": ("String", "", None)}
    md = read_model_description(str(fmus["ComanipBridge"]))
    assert md.coSimulation.canHandleVariableCommunicationStepSize is False


def _carried(fmu, private="resources/comanip_private/comanip/"):
    """The Python files an FMU carries under its comanip_private/comanip/ (its copy of comanip), relative to it."""
    with zipfile.ZipFile(fmu) as z:
        return {n.removeprefix(private) for n in z.namelist() if n.startswith(private) and n.endswith(".py")}


def test_only_the_bridge_carries_the_wire_protocol(fmus):
    for name, path in fmus.items():
        assert any(f.startswith("hil_link/") for f in _carried(path)) == (name == "ComanipBridge"), name
    assert {f for f in _carried(fmus["ComanipBridge"]) if not f.startswith("hil_link/")} == {
        "__init__.py", "controller/interface.py", "plant/errors.py", "plant/faults.py", "plant/time_grid.py",
        "plant/xmlsafe.py"}


def test_hil_ssp_is_generated_and_swaps_only_the_controller(fmus, tmp_path):
    written = write_hil_ssp(tmp_path, fmus)
    for path in written:
        assert path.read_text() == (SSP_DIR / path.name).read_text(), f"ssp/{path.name} is stale: " \
                                                                       "python -m comanip.orchestrator.hil.system"
    assert read_ssv(SSP_DIR / "hil.ssv") == {k: v for k, v in read_ssv(SSP_DIR / "paper.ssv").items()
                                             if k.split(".")[0] in ("Plant", "Human")} == hil_parameters()
    hil, base = read_ssd(SSP_DIR / "comanip-hil.ssd"), read_ssd(SSP_DIR / "comanip.ssd")
    assert hil.connections == base.connections and hil.order == base.order == ["Human", "Controller", "Plant"]
    assert (hil.step_size, hil.scheme, hil.start_time) == (base.step_size, base.scheme, base.start_time)
    assert list(hil.components) == list(base.components)
    assert hil.components["Controller"].source == "resources/ComanipBridge.fmu"
    for name in ("Plant", "Human"):
        assert hil.components[name] == base.components[name]
    signals = {n: c for n, c in base.components["Controller"].connectors.items() if c.kind != "parameter"}
    assert {n: c for n, c in hil.components["Controller"].connectors.items() if c.kind != "parameter"} == signals
    assert all(k.split(".")[0] in ("Plant", "Human") for k in hil.parameters)


def test_bridge_refuses_to_save_the_targets_state(target):
    # Through the master (its one process-wide logger): fmpy's default callbacks, as in tests/fmu_driver.py,
    # can leave a dangling logger that crashes the process when an FMU logs an error.
    from fmpy.fmi1 import FMICallException

    system = read_ssd(SSP_DIR / "comanip-hil.ssd")
    with CoSimulation(system, MasterOptions(stop_time=0.01, parameters={"Controller.port": target.port})) as sim:
        sim.run()
        with pytest.raises(FMICallException, match="status 3"):
            sim.instances["Controller"].fmu.getFMUstate()
    assert any("fmi2GetFMUstate is not supported" in text for _, status, text, _ in sim.log if status == 3)
    assert target.wait_for(r"STOP after 100 steps")


# ---------------------------------------------------------------------------- whole runs


def test_run_hil_equals_the_in_process_controller_bit_for_bit(hil_reference, target, tmp_path):
    proc = comanip_run("--hil", "--stop-time", str(STOP), "--no-plots", "--out", str(tmp_path),
                       "--set", f"Controller.port={target.port}")
    assert proc.returncode == 0, proc.stderr
    for mode in ("es", "baseline"):
        _assert_identical(Result.from_csv(tmp_path / f"{mode}.csv"), Result.from_csv(hil_reference / f"{mode}.csv"))
    got, want = (json.loads((d / "metrics.json").read_text()) for d in (tmp_path, hil_reference))
    timing = ("wall_time_s", "real_time_factor")
    for mode in ("es", "baseline"):  # (metrics.json's "provenance" differs between any two runs)
        assert {k: v for k, v in got[mode].items() if k not in timing} == \
               {k: v for k, v in want[mode].items() if k not in timing}
    assert target.wait_for(r"START mode 0") and target.wait_for(rf"STOP after {round(STOP / 1e-4)} steps")


def test_target_killed_mid_run_stops_within_the_timeout_with_a_partial_result(hil_reference, tmp_path):
    timeout_s = 0.5
    target = TargetProcess()
    returncode, err, elapsed = kill_target_mid_run(target, tmp_path, timeout_s, r"session 0x\w+ from",
                                                   settle_s=0.3)  # mid-run
    print(f"kill -> run ended: {elapsed:.3f} s (timeout_s = {timeout_s} s)")
    assert returncode == 1
    assert elapsed < timeout_s + 2.0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    m = re.search(r"no reply from target 127\.0\.0\.1:(\d+) to STEP k = (\d+) \(t = ([\d.e-]+) s\) within "
                  r"timeout_s = 0\.5 s \(waited ([\d.]+) s, sent \d+ times; port unreachable", lines[0])
    assert m, lines[0]
    port, k, t, waited = int(m.group(1)), int(m.group(2)), float(m.group(3)), float(m.group(4))
    assert port == target.port and t == pytest.approx(k * 1e-4) and waited >= timeout_s
    partial = tmp_path / "es.partial.csv"
    assert not (tmp_path / "es.csv").exists() and str(partial) in lines[0]
    status = json.loads((tmp_path / "metrics.json").read_text())
    assert status["es"]["status"] == "partial" and f"STEP k = {k} " in status["es"]["error"]
    got = Result.from_csv(partial)
    assert len(got) == k + 1 and got.time[-1] == pytest.approx(k * 1e-4)
    ref = Result.from_csv(hil_reference / "es.csv")
    # every completed step, bit for bit; not the reference's last row (a run's end: the Human's output held)
    _assert_identical(got, ref, rows=min(k, len(ref) - 1))


def _junk_sender(port, session, stop, sent):
    """Inject malformed, duplicated and out-of-order datagrams into the target's port from a foreign socket."""
    step = hp.encode(hp.STEP, session, 7, 0, 3, 3e-4, 1e-4, 0.5, 2.0, 0.0, 0.0)
    kinds = {
        "bad_magic": b"\x00MNP" + step[4:],
        "bad_version": step[:4] + b"\x07" + step[5:],
        "bad_type": step[:5] + b"\x63" + step[6:],
        "bad_flags": step[:6] + b"\x00\x02" + step[8:],
        "bad_length": step[:-8],
        "short": step[:10],
        "oversized": step + bytes(1000),
        "bad_value": hp.encode(hp.STEP, session, 7, 9, 3, 3e-4, 1e-4, 0.5, 2.0, 0.0, 0.0),
        "unexpected": hp.encode(hp.OUTPUT, session, 7, 7, 3, *([0.0] * 7)),
        "wrong_session": hp.encode(hp.STEP, session ^ 0xFFFF, 7, 0, 3, 3e-4, 1e-4, 0.5, 2.0, 0.0, 0.0),
        "wrong_peer": step,  # the right session, a stale step, from another address
    }
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.setblocking(False)
        while not stop.is_set():
            for kind, data in kinds.items():
                for _ in range(2):  # duplicated
                    sock.sendto(data, ("127.0.0.1", port))
                    sent[kind] += 1
            try:
                while True:
                    sock.recv(2048)  # the target's ERROR replies to the wrong session
            except BlockingIOError:
                pass
            time.sleep(0.005)


def test_junk_at_both_ends_is_dropped_and_counted_and_changes_nothing(hil_reference):
    target = TargetProcess("--chaos", "11")
    stop, sent = threading.Event(), dict.fromkeys(
        ("bad_magic", "bad_version", "bad_type", "bad_flags", "bad_length", "short", "oversized", "bad_value",
         "unexpected", "wrong_session", "wrong_peer"), 0)
    sender = None
    try:
        system = read_ssd(SSP_DIR / "comanip-hil.ssd")
        options = MasterOptions(stop_time=STOP, parameters={"Controller.port": target.port, "Controller.mode": 1})
        with CoSimulation(system, options) as sim:
            session = int(target.wait_for(r"session 0x(\w+) from").group(1), 16)
            sender = threading.Thread(target=_junk_sender, args=(target.port, session, stop, sent), daemon=True)
            sender.start()
            result = sim.run()
            stop.set()
            sender.join()
        log = [text for name, status, text, _ in sim.log if name == "Controller" and "counters=" in text]
    finally:
        stop.set()
        target.stop()
    _assert_identical(result, Result.from_csv(hil_reference / "es.csv"))
    # the bridge's end: the target's fault injector's datagrams, each dropped and counted by reason
    assert len(log) == 1, sim.log
    bridge = json.loads(log[0].split("counters=", 1)[1])
    injected = target.chaos_injected()
    print("bridge:", log[0].split(" counters=")[0], "\ninjected:", injected)
    for kind, n in injected.items():
        assert n > 0, kind
        if kind == "drop":
            assert bridge["retransmits"] >= n
        elif kind in ("duplicate", "stale"):
            assert bridge[kind] >= n
        else:
            assert bridge[kind] == n, kind
    # the target's end: the test's junk, each dropped and counted by reason; the lost replies' requests
    # answered from the cache
    counters = target.counters()
    print("target:", counters, "\nsent:", sent)
    for kind, n in sent.items():
        assert n > 0 and counters[kind] == n, kind
    assert counters["duplicates_answered"] >= injected["drop"] and counters["steps"] == round(STOP / 1e-4)


# ---------------------------------------------------------------------------- refusals


def test_no_target_fails_at_initialisation_naming_it(fmus):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    system = read_ssd(SSP_DIR / "comanip-hil.ssd")
    options = MasterOptions(stop_time=0.01, parameters={"Controller.port": port, "Controller.timeout_s": 0.2})
    with pytest.raises(SimulationError, match=rf"Controller: fmi2ExitInitializationMode failed: Controller: no reply "
                                              rf"from target 127\.0\.0\.1:{port} to START within timeout_s = 0\.2 s"):
        CoSimulation(system, options)


def test_another_step_size_is_refused_as_by_the_controller_fmu(target):
    system = read_ssd(SSP_DIR / "comanip-hil.ssd")
    options = MasterOptions(stop_time=0.01, step_size=1.5e-4, parameters={"Controller.port": target.port})
    with CoSimulation(system, options) as sim, pytest.raises(SimulationError) as info:
        sim.run()
    assert ("communication step 0.00015 s at t = 0.0 s is not a whole multiple of the FMU's fixed step "
            "h = 0.0001 s") in str(info.value)


def test_real_time_run_reports_overruns_in_metrics(target, tmp_path):
    proc = comanip_run("--hil", "--real-time", "--mode", "es", "--stop-time", "0.1", "--no-plots",
                       "--out", str(tmp_path), "--set", f"Controller.port={target.port}")
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())["es"]
    assert isinstance(metrics["overruns"], int) and 0 <= metrics["overruns"] <= metrics["steps"] == 1000
    assert metrics["wall_time_s"] >= 1000 * 1e-4  # paced: step k starts at its deadline k h; the run ends at n h


def test_the_controller_parameters_are_not_the_bridges():
    assert Path(SSP_DIR / "comanip-hil.ssd").exists()
    proc = comanip_run("--hil", "--set", "Controller.K_0=1", "--stop-time", "0.01")
    assert proc.returncode == 2 and "component Controller has no parameter 'K_0'" in proc.stderr
