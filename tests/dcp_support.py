"""Shared by the tests/test_dcp_*.py files: descriptions, a raw-datagram probe, the DCPLib snapshot build.

The DCPLib snapshot (``<shared>/vendor/DCPLib-39e16f0.tar.gz``, BSD-3) is built by
``<shared>/tools/build-dcplib.sh`` into the pytest cache, keyed by the tarball's hash, and reused;
``<shared>`` is ``$COMANIP_SHARED`` or ``<repo>/../shared``.  Nothing from DCPLib is copied into the
repository: tests read its example descriptions and its XSD from the build folder.  When a
prerequisite is missing the DCPLib tests skip with a reason naming what to install, or fail if
``COMANIP_REQUIRE_OPTIONAL=1`` (CI).
"""

import contextlib
import hashlib
import shutil
import socket
import struct
import subprocess
import tempfile
import time
import uuid
from pathlib import Path

import pytest
from comanip.hil_link.dcp import dcpx
from comanip.hil_link.dcp.constants import DataType
from comanip.orchestrator.hil.dcpx_schema import extract_xsd

from tests.optional import unavailable
from tests.vendor_build import build_snapshot, file_lock

ROOT = Path(__file__).resolve().parents[1]
SNAPSHOT = "DCPLib-39e16f0"
DEBIAN = ("libasio-dev", "libxerces-c-dev", "libzip-dev", "cmake", "g++", "make")
EXAMPLES = "slave master struc_param_slave"  # the example programs the tests run
BUILD_TIMEOUT_S = 900

DUMMY_UUID = "4f1c2a8e-1d3b-4c5e-9a7b-0c1d2e3f4a5b"


def dummy_description(port=0, host="127.0.0.1"):
    """The tests' dummy slave: inputs u (Float64), n (Int32); outputs y = 2 u + k, m = n + 1, t = k h."""
    V = dcpx.Variable
    steps = dict(fixed_steps=False, min_steps=1, max_steps=1000)
    return dcpx.SlaveDescription(
        name="comanip_dcp_dummy", uuid=DUMMY_UUID, soft_real_time=True, non_real_time=dcpx.NonRealTime(1, False, 1, 10),
        resolutions=[dcpx.Resolution(1, 10000, fixed=True)], control_host=host, control_port=port,
        io_ports=dcpx.PortSet(ranges=[(1024, 65535)]),
        capabilities={"canAcceptConfigPdus": True, "canHandleReset": True, "canHandleVariableSteps": True},
        attributes={"generationTool": "comanip tests"},
        variables=[V("u", 10, "Input", DataType.float64, (0.0,), type_attributes={"unit": "m"}),
                   V("n", 11, "Input", DataType.int32, (0,)),
                   V("y", 20, "Output", DataType.float64, type_attributes={"unit": "m"}, **steps),
                   V("m", 21, "Output", DataType.int32, **steps),
                   V("t", 22, "Output", DataType.float64, type_attributes={"unit": "s"}, **steps)])


def example_like_description(port=0):
    """A description shaped like DCPLib's example slave's: SRT only, fixed 1/100 s, input a (vr 2), output y (vr 1)."""
    V = dcpx.Variable
    return dcpx.SlaveDescription(
        name="example_like", uuid="0a1b2c3d-4e5f-4a6b-8c7d-9e0f1a2b3c4d", soft_real_time=True,
        resolutions=[dcpx.Resolution(1, 100, fixed=True)], control_host="127.0.0.1", control_port=port,
        io_ports=dcpx.PortSet(host="127.0.0.1", ranges=[(2048, 65535)]),
        param_ports=dcpx.PortSet(host="127.0.0.1", ranges=[(2048, 65535)]),
        capabilities={"canAcceptConfigPdus": True, "canHandleReset": True, "canHandleVariableSteps": True},
        variables=[V("y", 1, "Output", DataType.float64, (10.0,)), V("a", 2, "Input", DataType.float64, (0.0,))])


def dummy_step(k, t, dt, inputs):
    return {"y": 2.0 * inputs["u"] + k, "m": inputs["n"] + 1, "t": t}


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def udp_port_free(port):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


# ---------------------------------------------------------------------------- raw probe


def _req(ptype, seq, receiver, body=b""):
    return struct.pack("<BHB", ptype, seq, receiver) + body


def probe_cases(slave_uuid, op_mode, slave_port):
    """(label, datagram, answers) triples: DCP's refusals and drops, for a slave like DCPLib's example one.

    ``answers`` are the datagrams (hex) DCPLib's dcpslave (snapshot 39e16f0) sends back, measured on
    loopback; test_dcp_interop.py measures them again.

    The slave must be fresh (ALIVE) and take SRT (op_mode 1) with a fixed resolution 1/100 s, input
    a (vr 2, Float64), output y (vr 1) and DAT_input_output ports 2048..65535.  Every case here was
    run against DCPLib's dcpslave; cases that make it abort (unknown type ids, response PDUs, an
    invalid scope or transport protocol: its DEBUG log templates throw) or that it answers from a
    stale buffer (datagrams shorter than a header) are left out.
    """
    u = uuid.UUID(slave_uuid).bytes
    lo = 0x7F000001

    def reg(seq, receiver, state, uid=u, mode=op_mode, major=1, minor=0):
        return _req(0x01, seq, receiver, struct.pack("<B16sBBB", state, uid, mode, major, minor))

    return [
        ("STC_register", reg(0, 1, 0),
         ['b0000001', 'e00101']),
        ("STC_prepare, sequence id 5 instead of 1", _req(0x03, 5, 1, b"\x01"),
         ['b105000101001320']),
        ("STC_prepare, state_id PREPARED", _req(0x03, 1, 1, b"\x03"),
         ['b101000102000d20']),
        ("STC_prepare for receiver 2", _req(0x03, 2, 2, b"\x01"),
         []),
        ("STC_prepare of 4 bytes", _req(0x03, 2, 1),
         ['b102000103000120']),
        ("STC_prepare of 6 bytes", _req(0x03, 3, 1, b"\x01\x00"),
         ['b103000104000120']),
        ("INF_state of 5 bytes", _req(0x80, 4, 1, b"\x00"),
         ['b104000105000120']),
        ("INF_state, sequence id repeated", _req(0x80, 4, 1),
         ['b104000105001320']),
        ("INF_error in CONFIGURATION", _req(0x81, 5, 1),
         ['b105000106000310']),
        ("DAT_input_output for an unknown data id", struct.pack("<BHH", 0xF0, 0, 9) + bytes(8),
         []),
        ("INF_state of 1504 bytes", _req(0x80, 6, 1, bytes(1500)),
         ['b106000107000120']),
        ("INF_state of 1020 bytes", _req(0x80, 7, 1, bytes(1016)),
         ['b107000108000120']),
        ("INF_state", _req(0x80, 8, 1),
         ['b208000101']),
        ("STC_do_step in SRT", _req(0x07, 9, 1, struct.pack("<BI", 1, 1)),
         ['b10900010a000540']),
        ("CFG_time_res 1/1000 s (fixed 1/100)", _req(0x20, 10, 1, struct.pack("<II", 1, 1000)),
         ['b10a00010b000f20']),
        ("CFG_input for vr 99", _req(0x22, 11, 1, struct.pack("<HHQB", 1, 0, 99, 9)),
         ['b10b00010c001220']),
        ("CFG_input, a String into a Float64", _req(0x22, 12, 1, struct.pack("<HHQB", 1, 0, 2, 10)),
         ['b10c00010d000b20']),
        ("CFG_source_network_information, port 1000", _req(0x26, 13, 1, struct.pack("<HBHI", 1, 0, 1000, lo)),
         ['b10d00010e000720']),
        ("CFG_output for an input", _req(0x23, 14, 1, struct.pack("<HHQ", 2, 0, 2)),
         ['b10e00010f001220']),
        ("CFG_input", _req(0x22, 15, 1, struct.pack("<HHQB", 1, 0, 2, 9)),
         ['b00f0001']),
        ("STC_prepare without network information", _req(0x03, 16, 1, b"\x01"),
         ['b110000111000430']),
        ("CFG_source_network_information", _req(0x26, 17, 1, struct.pack("<HBHI", 1, 0, slave_port, lo)),
         ['b0110001']),
        ("CFG_clear", _req(0x24, 18, 1),
         ['b0120001']),
        ("INF_state after CFG_clear, sequence id 19", _req(0x80, 19, 1),
         ['b113000101001320']),
        ("INF_state after CFG_clear, sequence id 1", _req(0x80, 1, 1),
         ['b201000101']),
        ("STC_stop in CONFIGURATION", _req(0x09, 2, 1, b"\x01"),
         ['b102000103000310']),
        ("STC_deregister (slave 1)", _req(0x02, 3, 1, b"\x01"),
         ['b0030001', 'e00100']),
        ("INF_state in ALIVE for receiver 7", _req(0x80, 8, 7),
         ['b208000700']),
        ("STC_deregister in ALIVE", _req(0x02, 11, 1, b"\x00"),
         ['b10b000001000310']),
        ("STC_register, state_id PREPARED", reg(20, 1, 3),
         ['b114000115000d20']),
        ("STC_register, another UUID", reg(21, 1, 0, uid=bytes(16)),
         ['b115000116001120']),
        ("STC_register, HRT", reg(22, 1, 0, mode=0),
         ['b116000117000820']),
        ("STC_register, DCP 2.0", reg(23, 1, 0, major=2),
         ['b117000118000520']),
        ("STC_register, DCP 1.1", reg(24, 1, 0, minor=1),
         ['b118000119000620']),
        ("STC_register as slave 5", reg(40, 5, 0),
         ['b0280005', 'e00501']),
        ("STC_deregister, state_id PREPARED", _req(0x02, 41, 5, b"\x03"),
         ['b12900052a000d20']),
        ("STC_deregister (slave 5)", _req(0x02, 42, 5, b"\x01"),
         ['b02a0005', 'e00500']),
    ]


def run_probe(address, cases, first_s=0.15, quiet_s=0.04):
    """Send each case's datagram to ``address`` from one socket; [(label, [response hex, ...]), ...]."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    out = []
    try:
        for label, data, _ in cases:
            s.sendto(data, address)
            got = []
            s.settimeout(first_s)
            while True:
                try:
                    d, _ = s.recvfrom(4096)
                except TimeoutError:
                    break
                got.append(d.hex())
                s.settimeout(quiet_s)
            out.append((label, got))
    finally:
        s.close()
    return out


# ---------------------------------------------------------------------------- DCPLib


def dcplib_build(cache):
    """The built DCPLib snapshot (folder with install/, build/, src/); skip or fail if it cannot be had."""
    return build_snapshot(cache, "DCPLib", SNAPSHOT, "build-dcplib.sh", DEBIAN, BUILD_TIMEOUT_S,
                          env={"EXAMPLES": EXAMPLES})


def build_test_master(build, cache, name="dcp_test_master"):
    """tests/native/dcp/<name>.cpp compiled against the snapshot's headers (cached by the hash of the
    sources: it and the session header it includes)."""
    src = ROOT / "tests" / "native" / "dcp" / f"{name}.cpp"
    session = src.with_name("dcp_master_session.hpp")
    cxx = shutil.which("g++")
    if cxx is None:
        unavailable("the C++ test master needs g++ (apt-get install -y --no-install-recommends g++)")
    digest = hashlib.sha256(src.read_bytes() + session.read_bytes() + str(build).encode()).hexdigest()[:16]
    exe = Path(cache.mkdir("dcp-test-master")) / f"{name}-{digest}"
    if exe.is_file():
        return exe
    inc = build / "install" / "include" / "DCPLib"
    tmp = exe.with_suffix(".tmp")
    cmd = [cxx, "-std=c++17", "-O1", "-DASIO_STANDALONE"] + [f"-I{inc / p}" for p in ("core", "master", "ethernet",
                                                                                        "xml")]
    cmd += ["-o", str(tmp), str(src), "-lxerces-c", "-lpthread"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        pytest.fail(f"compiling the DCP test master failed:\n{' '.join(cmd)}\n{r.stderr[-3000:]}")
    tmp.replace(exe)
    return exe


def xsd_dir(build, tmp_path_factory):
    """The DCP 1.0 schema files, extracted from the snapshot's XSD.hpp into a temporary folder."""
    header = build / "src" / SNAPSHOT / "include" / "xml" / "dcp" / "xml" / "XSD.hpp"
    return extract_xsd(header, tmp_path_factory.mktemp("dcp-xsd"))


@contextlib.contextmanager
def example_ports():
    """DCPLib's examples use 127.0.0.1:8080 (slave) and :8081 (master): one test session at a time."""
    with file_lock(Path(tempfile.gettempdir()) / "comanip-dcplib-ports.lock", 300, "ports 8080/8081"):
        busy = [p for p in (8080, 8081) if not udp_port_free(p)]
        if busy:
            unavailable(f"DCPLib's example programs need UDP ports 127.0.0.1:{busy} free, which something else uses")
        yield


@contextlib.contextmanager
def process(cmd, cwd, log):
    """Run ``cmd`` (output to ``log``) for the duration of the block; always ended by its pid."""
    fh = open(log, "w")
    p = subprocess.Popen([str(c) for c in cmd], cwd=cwd, stdout=fh, stderr=subprocess.STDOUT)
    try:
        yield p
    finally:
        if p.poll() is None:
            p.kill()
        try:
            p.wait(timeout=10)
        finally:
            fh.close()


def wait_udp_bound(port, timeout_s=5.0):
    """Wait until something binds 127.0.0.1:port (the example slaves open their socket at start-up)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not udp_port_free(port):
            return True
        time.sleep(0.02)
    return False


if __name__ == "__main__":  # python -m tests.dcp_support (.ci/run): build DCPLib into the cache the tests use
    import sys

    from tests.omsimulator_support import RepositoryCache

    try:
        print(dcplib_build(RepositoryCache()))
    except (pytest.skip.Exception, pytest.fail.Exception) as exc:
        print(f"DCPLib: {exc}", file=sys.stderr)
        sys.exit(1)
