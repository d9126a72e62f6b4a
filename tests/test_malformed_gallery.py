"""The malformed-input gallery: hostile and careless input, one table, docs/commands.md's promise asserted for each.

CLI cases (``tests/gallery/archive_cases.py``: archives, ``ssp validate|unpack|repack|pack``, ``run --ssp``;
``tests/gallery/cli_cases.py``: ``comanip run``, when present) go through ``comanip``'s entry point, in this
process or, where a case needs it (a resource limit), in a child process.  For each: the exit status (2 for a
user error), exactly one line on stderr naming the file or parameter, no traceback, nothing written anywhere
but the command's output (the case's folder, the FMU cache folder and the repository's ``results/`` are compared
before and after), no temporary file or folder left (a private TMPDIR, and no ``*.tmp-*``), and no
complete-looking result (the outputs the command would write do not exist).

FMU cases go through fmpy's ``FMU2Slave`` with fmpy's own calls, as a careless host makes them, against the
pythonfmu FMUs and against their native twins (docs/native-twins.md; the HIL bridge has none): each ends in a
call that must return fmi2Error (never fmi2Fatal, never fmi2OK) with a message naming the instance and what
was refused, and leave the FMU's values as they were.
"""

import contextlib
import importlib
import importlib.util
import io
import math
import os
import resource
import signal
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest
from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR

from tests.gallery import archive_cases
from tests.gallery.archive_cases import Bench, Case
from tests.native_fmus import KINDS, NATIVE_MODELS, native_fmus  # noqa: F401 (native_fmus: a fixture)

REPO_ROOT = Path(__file__).resolve().parents[1]

# the run-cli cases (tests/gallery/cli_cases.py) are merged separately: until then there are none
CLI_CASES_MODULE = "tests.gallery.cli_cases"
cli_cases = importlib.import_module(CLI_CASES_MODULE) if importlib.util.find_spec(CLI_CASES_MODULE) else None

MIN_CLI_CASES = 45  # the issue asks for at least 45 CLI cases in the gallery


def _as_case(entry):
    """A CLI case in this file's form: an archive_cases.Case, or a dict of its fields."""
    return entry if isinstance(entry, Case) else Case(**entry)


CLI_CASES = list(archive_cases.CASES)
if cli_cases is not None and not hasattr(cli_cases, "run_case"):  # cases in this file's form: this runner
    CLI_CASES += [_as_case(c) for c in cli_cases.CASES]
OWN_RUNNER_CASES = (list(cli_cases.CASES) + list(getattr(cli_cases, "KEEPS", []))
                    if cli_cases is not None and hasattr(cli_cases, "run_case") else [])


@pytest.fixture(scope="session")
def packed(fmus, tmp_path_factory):
    """The pristine archive every case starts from (``comanip ssp pack``'s), read only."""
    from comanip.orchestrator.system.archive import pack

    return pack(tmp_path_factory.mktemp("gallery") / "comanip.ssp")


def _tree(folder, skip=()):
    """{relative path: (kind, size, mtime_ns)} of everything below ``folder`` (links not followed)."""
    out = {}
    for here, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = Path(here) / name
            rel = path.relative_to(folder).as_posix()
            if any(rel == s or rel.startswith(s + "/") for s in skip):
                continue
            st = path.lstat()  # a folder by its name only: its mtime moves when an output is made and removed
            out[rel] = (st.st_mode >> 12, 0, 0) if path.is_dir() else (st.st_mode >> 12, st.st_size, st.st_mtime_ns)
    return out


def _repository_outputs():
    folders = {"fmus": DEFAULT_FMU_DIR, "results": REPO_ROOT / "results"}
    return {name: _tree(folder) for name, folder in folders.items() if folder.exists()}


def _in_process(argv):
    from comanip.orchestrator.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse
            status = exc.code
        except BaseException:  # what a user would see as a traceback
            err.write(traceback.format_exc())
            status = "exception"
    return status, out.getvalue(), err.getvalue()


def _in_child(argv, work, tmpdir, rlimit_fsize):
    def limits():
        if rlimit_fsize is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write beyond the limit fails (EFBIG), as on a full disk
            resource.setrlimit(resource.RLIMIT_FSIZE, (rlimit_fsize, rlimit_fsize))

    env = dict(os.environ, TMPDIR=str(tmpdir), PYTHONPATH=os.pathsep.join(
        p for p in (str(REPO_ROOT), os.environ.get("PYTHONPATH")) if p))
    proc = subprocess.run([sys.executable, "-m", "comanip", *argv], cwd=work, env=env, capture_output=True,
                          text=True, timeout=300, preexec_fn=limits)
    return proc.returncode, proc.stdout, proc.stderr


def _fill(text, names):
    return text.format(**names) if isinstance(text, str) else text


@pytest.mark.parametrize("case", CLI_CASES, ids=[c.name for c in CLI_CASES])
def test_cli_case(case, packed, tmp_path, monkeypatch):
    work, tmpdir = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmpdir.mkdir()
    names = (case.setup(Bench(work, packed)) if case.setup else None) or {}
    argv = [_fill(a, names) for a in case.argv]
    outputs = [_fill(o, names) for o in case.outputs]
    before, repo_before = _tree(tmp_path, skip=["tmp"]), _repository_outputs()
    if case.process:
        status, stdout, stderr = _in_child(argv, work, tmpdir, case.rlimit_fsize)
    else:
        monkeypatch.chdir(work)
        monkeypatch.setattr("tempfile.tempdir", str(tmpdir))
        monkeypatch.setenv("TMPDIR", str(tmpdir))
        status, stdout, stderr = _in_process(argv)
    text = f"comanip {' '.join(argv)}\nstatus {status}\nstdout:\n{stdout}\nstderr:\n{stderr}"
    assert "Traceback" not in stdout + stderr, text
    assert status == case.status, text
    words, named = _fill(case.words, names), _fill(case.names, names)
    if case.stream == "stderr":
        lines = stderr.splitlines()
        assert len(lines) == 1, text
        assert words in lines[0] and named in lines[0], text
    else:  # validate's verdict: the problems on stdout, a summary last, nothing on stderr
        lines = stdout.splitlines()
        assert stderr == "", text
        assert lines and lines[-1].endswith("problem(s)") and lines[-1].startswith(argv[-1]), text
        assert any(words in line and named in line for line in lines[:-1]), text
    for o in outputs:
        assert not (work / o).exists(), f"{o} exists: a result that may look complete\n{text}"
    assert list(tmpdir.iterdir()) == [], f"temporary files left: {list(tmpdir.iterdir())}\n{text}"
    after = _tree(tmp_path, skip=["tmp"])
    assert after == before, f"written outside the output: {sorted(set(after.items()) ^ set(before.items()))}\n{text}"
    assert _repository_outputs() == repo_before, f"the FMU cache or the repository's results changed\n{text}"
    assert not Path("/tmp/comanip-gallery-evil.txt").exists()


if OWN_RUNNER_CASES:
    @pytest.mark.parametrize("case", OWN_RUNNER_CASES,
                             ids=[c["id"] if isinstance(c, dict) else str(c) for c in OWN_RUNNER_CASES])
    def test_cli_case_with_its_own_runner(fmus, case, tmp_path):
        cli_cases.run_case(case, tmp_path)


def test_the_gallery_has_the_cli_cases_the_issue_asks_for():
    cases = CLI_CASES + OWN_RUNNER_CASES
    assert len(cases) >= MIN_CLI_CASES, len(cases)
    names = [c.name for c in CLI_CASES]
    assert len(set(names)) == len(names), "case names must be unique (they are the test ids)"
    shown = {c.issue_item for c in CLI_CASES}
    assert {"1", "2", "3", "4", "5", "11", "12"} <= shown  # this gallery's items of issue 12 (CLI side)


# ------------------------------------------------------------------ the FMUs, driven by a careless host

@dataclass
class FmuCase:
    name: str
    fmu: str  # model identifier
    calls: list  # (call, *args) in order; every call but the last must succeed, the last must be refused
    words: str  # in the refusal's message (with the instance's name)
    unchanged: tuple = ()  # variables whose values the refused call must not change
    item: str = ""
    target: bool = False  # the bridge's cases that need a running ``comanip target``


INIT = [("setupExperiment",), ("enterInitializationMode",), ("exitInitializationMode",)]
STEP = ("doStep", 0.0, 1e-4)
NAN = float("nan")


def _fmu_cases():
    cases = []
    for fmu, fixed, output, inp in (("ComanipPlant", "l1", "x", "tau1"), ("ComanipHuman", "K", "F_H_x", "x"),
                                    ("ComanipController", "l1", "tau1", "q1")):
        short = fmu[len("Comanip"):]
        cases += [
            FmuCase(f"{short}: doStep before initialisation", fmu, [STEP],
                    "fmi2DoStep is not allowed in state instantiated", item="17"),
            FmuCase(f"{short}: doStep in initialisation mode", fmu, [("setupExperiment",),
                                                                    ("enterInitializationMode",), STEP],
                    "fmi2DoStep is not allowed in state initialisation mode", item="17"),
            FmuCase(f"{short}: doStep after terminate", fmu, [*INIT, STEP, ("terminate",), ("doStep", 1e-4, 1e-4)],
                    "fmi2DoStep is not allowed in state terminated", item="17"),
            FmuCase(f"{short}: doStep h < 0", fmu, [*INIT, ("doStep", 0.0, -1e-4)], "must be finite and > 0",
                    item="14"),
            FmuCase(f"{short}: doStep h = 0", fmu, [*INIT, ("doStep", 0.0, 0.0)], "must be finite and > 0",
                    item="14"),
            FmuCase(f"{short}: doStep h = NaN", fmu, [*INIT, ("doStep", 0.0, NAN)], "must be finite and > 0",
                    item="14"),
            FmuCase(f"{short}: time goes back", fmu, [*INIT, STEP, ("doStep", 1e-4, 1e-4), STEP],
                    "is not", item="14"),
            FmuCase(f"{short}: time jumps", fmu, [*INIT, STEP, ("doStep", 0.5, 1e-4)], "is not", item="14"),
            FmuCase(f"{short}: a fixed parameter after initialisation", fmu, [*INIT, ("setReal", fixed, 0.7)],
                    f"{fixed} is a fixed parameter", unchanged=(fixed,), item="15"),
            FmuCase(f"{short}: a fixed parameter after a step", fmu, [*INIT, STEP, ("setReal", fixed, 0.7)],
                    f"{fixed} is a fixed parameter", unchanged=(fixed,), item="15"),
            FmuCase(f"{short}: writing an output", fmu, [*INIT, ("setReal", output, 1.0)],
                    f"{output} has causality output", unchanged=(output,), item="15"),
            FmuCase(f"{short}: an input and an output in one call", fmu,
                    [*INIT, ("setReal", (inp, output), (1.0, 2.0))], f"{output} has causality output",
                    unchanged=(inp, output), item="15"),
            FmuCase(f"{short}: setInteger of a Real", fmu, [*INIT, ("setInteger", fixed, 1)],
                    f"{fixed} (valueReference", unchanged=(fixed,), item="15"),
            FmuCase(f"{short}: no such value reference", fmu, [*INIT, ("setReal", 99999, 1.0)],
                    "no variable has valueReference 99999", item="15"),
            FmuCase(f"{short}: NaN input", fmu, [*INIT, ("setReal", inp, NAN), STEP], "", item="16"),
            # issue 23: what pythonfmu answered with fmi2Fatal (or a crash), or let through
            FmuCase(f"{short}: getReal of no such value reference", fmu, [*INIT, ("getReal", 99999)],
                    "fmi2GetReal: no variable has valueReference 99999", item="23.7"),
            FmuCase(f"{short}: getInteger of no such value reference", fmu, [*INIT, ("getInteger", 99999)],
                    "fmi2GetInteger: no variable has valueReference 99999", item="23.7"),
            FmuCase(f"{short}: getBoolean of no such value reference", fmu, [*INIT, ("getBoolean", 99999)],
                    "fmi2GetBoolean: no variable has valueReference 99999", item="23.7"),
            FmuCase(f"{short}: getString of value reference 2^32 - 1", fmu, [*INIT, ("getString", 2**32 - 1)],
                    "fmi2GetString: no variable has valueReference 4294967295", item="23.7"),
            FmuCase(f"{short}: getInteger of a Real", fmu, [*INIT, ("getInteger", fixed)],
                    f"fmi2GetInteger: {fixed} (valueReference", item="23.7"),
            FmuCase(f"{short}: getReal of a known and an unknown value reference", fmu,
                    [*INIT, ("getReal", (output, 99999))], "valueReference 99999 (vr[1])", item="23.7"),
            FmuCase(f"{short}: setInteger of value reference 2^31", fmu, [*INIT, ("setInteger", 2**31, 1)],
                    "no variable has valueReference 2147483648", item="23.7"),
            FmuCase(f"{short}: getReal before initialisation", fmu, [("getReal", output)],
                    "fmi2GetReal is not allowed in state instantiated", item="23.8"),
            FmuCase(f"{short}: setupExperiment with startTime NaN", fmu, [("setupExperiment", NAN)],
                    "startTime = nan s", item="23.8"),
            FmuCase(f"{short}: setupExperiment with stopTime < startTime", fmu, [("setupExperiment", 1.0, 0.5)],
                    "startTime = 1.0 s, stopTime = 0.5 s", item="23.8"),
            FmuCase(f"{short}: setupExperiment after initialisation", fmu, [*INIT, ("setupExperiment",)],
                    "fmi2SetupExperiment is not allowed in state stepComplete", item="23.8"),
            FmuCase(f"{short}: enterInitializationMode twice", fmu,
                    [("setupExperiment",), ("enterInitializationMode",), ("enterInitializationMode",)],
                    "fmi2EnterInitializationMode is not allowed in state initialisation mode", item="23.8"),
            FmuCase(f"{short}: exitInitializationMode twice", fmu, [*INIT, ("exitInitializationMode",)],
                    "fmi2ExitInitializationMode is not allowed in state stepComplete", item="23.8"),
            FmuCase(f"{short}: exitInitializationMode before entering it", fmu, [("exitInitializationMode",)],
                    "fmi2ExitInitializationMode is not allowed in state instantiated", item="23.8"),
            FmuCase(f"{short}: terminate before initialisation", fmu, [("terminate",)],
                    "fmi2Terminate is not allowed in state instantiated", item="23.8"),
            FmuCase(f"{short}: terminate twice", fmu, [*INIT, ("terminate",), ("terminate",)],
                    "fmi2Terminate is not allowed in state terminated", item="23.8"),
            FmuCase(f"{short}: enterInitializationMode after terminate", fmu,
                    [*INIT, ("terminate",), ("enterInitializationMode",)],
                    "fmi2EnterInitializationMode is not allowed in state terminated", item="23.8"),
            FmuCase(f"{short}: setReal of an input after terminate", fmu,
                    [*INIT, ("terminate",), ("setReal", inp, 1.0)], "fmi2SetReal is not allowed in state terminated",
                    unchanged=(inp,), item="23.8"),
            FmuCase(f"{short}: cancelStep (never a step in progress)", fmu, [*INIT, ("cancelStep",)],
                    "fmi2CancelStep is not allowed in state stepComplete", item="23.8"),
        ]
    cases += [
        FmuCase("Human: NaN position, the message", "ComanipHuman", [*INIT, ("setReal", "x", NAN), STEP],
                "non-finite input", item="16"),
        FmuCase("Controller: mode = 7 after initialisation", "ComanipController", [*INIT, ("setInteger", "mode", 7)],
                "mode is a fixed parameter", unchanged=("mode",), item="15"),
        FmuCase("Controller: mode = 7 before initialisation", "ComanipController",
                [("setupExperiment",), ("enterInitializationMode",), ("setInteger", "mode", 7),
                 ("exitInitializationMode",)], "parameter mode = 7 is out of range", item="15"),
        FmuCase("Controller: a step that is no multiple of h", "ComanipController", [*INIT, ("doStep", 0.0, 1.5e-4)],
                "is not a whole multiple", item="14"),
        FmuCase("Controller: setReal of an Integer", "ComanipController", [*INIT, ("setReal", "mode", 0.0)],
                "mode (valueReference", unchanged=("mode",), item="15"),
        FmuCase("Controller: T = 1e308 (overflows at initialisation)", "ComanipController",
                [("setupExperiment",), ("enterInitializationMode",), ("setReal", "T", 1e308),
                 ("exitInitializationMode",)], "parameter T = 1e+308 is out of range", item="23.7"),
        FmuCase("Controller: doStep(0, 1e308)", "ComanipController", [*INIT, ("doStep", 0.0, 1e308)],
                "communication step 1e+308 s at t = 0.0 s is more than 1000000", item="23.8"),
        FmuCase("Bridge: doStep before initialisation", "ComanipBridge", [STEP],
                "fmi2DoStep is not allowed in state instantiated", item="17"),
        FmuCase("Bridge: doStep after terminate", "ComanipBridge", [*INIT, STEP, ("terminate",),
                                                                    ("doStep", 1e-4, 1e-4)],
                "fmi2DoStep is not allowed in state terminated", item="17", target=True),
        FmuCase("Bridge: a fixed parameter after initialisation", "ComanipBridge",
                [*INIT, ("setReal", "timeout_s", 2.0)], "timeout_s is a fixed parameter", unchanged=("timeout_s",),
                item="15", target=True),
        FmuCase("Bridge: the host after initialisation", "ComanipBridge", [*INIT, ("setString", "host", "10.0.0.1")],
                "host is a fixed parameter", item="15", target=True),
        FmuCase("Bridge: writing an output", "ComanipBridge", [*INIT, ("setReal", "tau1", 1.0)],
                "tau1 has causality output", unchanged=("tau1",), item="15", target=True),
    ]
    return cases


FMU_CASES = _fmu_cases()
# every case against the pythonfmu FMUs and their native twins (docs/native-twins.md; the bridge has no native twin)
FMU_RUNS = [(case, kind) for case in FMU_CASES for kind in KINDS
            if kind == "pythonfmu" or case.fmu in NATIVE_MODELS]


@pytest.fixture(scope="module")
def unzipped(fmus):
    from fmpy import extract

    dirs = {name: extract(str(path)) for name, path in fmus.items()}
    yield dirs
    import shutil

    for d in dirs.values():
        shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="module")
def unzipped_native(request):
    from fmpy import extract

    dirs = {name: extract(str(path)) for name, path in request.getfixturevalue("native_fmus").items()}
    yield dirs
    import shutil

    for d in dirs.values():
        shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="module")
def hil_target():
    """One ``comanip target`` on a free loopback port for the bridge's cases, always stopped."""
    from tests.target_process import TargetProcess

    targets = []

    def get():
        if not targets:
            targets.append(TargetProcess())
        return targets[0]

    yield get
    for t in targets:
        t.stop()


class _Host:
    """One FMU instance driven with fmpy's FMU2Slave calls, variables by name, its log kept."""

    def __init__(self, fmu_path, unzipdir, name):
        from comanip.orchestrator.cosim.master import fmi2_callbacks
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(fmu_path))
        self.vars = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.messages = []
        self.callbacks = fmi2_callbacks(name, self.messages)
        self.fmu.instantiate(callbacks=self.callbacks)

    def vr(self, name):
        return name if isinstance(name, int) else self.vars[name].valueReference

    def value(self, name):
        v = self.vars[name]
        return {"Integer": self.fmu.getInteger, "String": self.fmu.getString}.get(v.type, self.fmu.getReal)(
            [v.valueReference])[0]

    def call(self, what, *args):
        f = self.fmu
        if what == "setupExperiment":
            start, stop = (args + (0.0, None))[:2] if args else (0.0, None)
            return f.setupExperiment(startTime=start, stopTime=stop)
        if what in ("getReal", "getInteger", "getBoolean", "getString"):
            names = args[0] if isinstance(args[0], tuple) else (args[0],)
            return getattr(f, what)([self.vr(n) for n in names])
        if what == "doStep":
            return f.doStep(currentCommunicationPoint=args[0], communicationStepSize=args[1])
        if what in ("setReal", "setInteger", "setString"):
            names, values = args
            names = names if isinstance(names, tuple) else (names,)
            values = values if isinstance(values, tuple) else (values,)
            return getattr(f, what)([self.vr(n) for n in names], list(values))
        return getattr(f, what)()


@pytest.mark.parametrize("case,kind", FMU_RUNS, ids=[f"{c.name} ({kind})" for c, kind in FMU_RUNS])
def test_fmu_case(case, kind, request, hil_target):
    from fmpy.fmi1 import FMICallException

    if kind == "native":
        fmus, unzipped = request.getfixturevalue("native_fmus"), request.getfixturevalue("unzipped_native")
    else:
        fmus, unzipped = request.getfixturevalue("fmus"), request.getfixturevalue("unzipped")
    host = _Host(fmus[case.fmu], unzipped[case.fmu], "careless")
    try:
        calls = list(case.calls)
        if case.fmu == "ComanipBridge" and case.target:  # point the bridge at the test's target before init
            t = hil_target()
            at = calls.index(("enterInitializationMode",)) + 1
            calls[at:at] = [("setString", "host", t.host), ("setInteger", "port", t.port)]
        for call in calls[:-1]:
            host.call(*call)
        before = {n: host.value(n) for n in case.unchanged}
        n_messages = len(host.messages)
        with pytest.raises(FMICallException) as info:
            host.call(*calls[-1])
        assert getattr(info.value, "status", None) == 3, f"{info.value} (want fmi2Error, not fmi2Fatal/fmi2Discard)"
        errors = [text for _, status, text, _ in host.messages[n_messages:] if status == 3]
        assert errors and all(text.startswith("careless: ") for text in errors), host.messages
        assert any(case.words in text for text in errors), errors
        after = {n: host.value(n) for n in case.unchanged}
        assert all(after[n] == before[n] or (math.isnan(after[n]) and math.isnan(before[n])) for n in before), \
            (before, after)
    finally:
        host.fmu.freeInstance()


def test_the_gallery_has_the_fmu_cases_the_issue_asks_for():
    items = {c.item for c in FMU_CASES}
    assert {"14", "15", "16", "17", "23.7", "23.8"} <= items
    assert {c.fmu for c in FMU_CASES if c.item == "17"} == {"ComanipPlant", "ComanipHuman", "ComanipController",
                                                           "ComanipBridge"}


# ------------------------------------------------------------------ the HIL link: no authentication

def test_a_stray_start_from_another_socket_ends_the_session(hil_target):
    """docs/hil-protocol.md, section 1: any local process's START takes the target over; the host's next STEP
    is refused with UNKNOWN_SESSION (a LinkError naming the target and the step), it never gets a wrong answer."""
    import socket

    from comanip.hil_link import comanip_v1 as hp

    t = hil_target()
    link = hp.Link(t.host, t.port, timeout_s=2.0, mode=1)
    stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        link.start(0.0)
        h, q = link.h, (0.5235987755982988, 2.0943951023931953, 0.0, 0.0)
        for k in range(10):
            link.step(k, k * h, h, *q)
        stray.settimeout(5.0)
        stray.sendto(hp.encode(hp.START, 0x5EC0DE, 1, 0, 1, 0, 0.0, 0.0), (t.host, t.port))
        reply = stray.recv(hp.RECV_BUFFER)
        assert hp.decode(bytearray(reply), len(reply), hp.REPLIES)[0] == hp.READY  # the stray sender is served
        with pytest.raises(hp.LinkError, match=r"refused STEP k = 10 .*UNKNOWN_SESSION"):
            link.step(10, 10 * h, h, *q)
    finally:
        stray.close()
        link.close()
