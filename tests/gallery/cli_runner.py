"""The runner of tests/gallery/cli_cases.py: one `comanip` command line per case, as a user runs it.

For each case: the exit status, exactly one line on stderr that contains the case's words (naming the
option, file or parameter), no traceback, nothing created in the working folder outside the output
folder, no temporary file or folder left in the process's TMPDIR, and no complete-looking result.
tests/test_malformed_gallery.py runs every case through ``run_case``.
"""
import contextlib
import json
import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest  # noqa: F401 - skips in _condition

REPO = Path(__file__).resolve().parents[2]
COMANIP = [sys.executable, "-m", "comanip"]
OUTPUT_ROOTS = ("out", "ro/out", "full/out")  # where a case's run may write


def _mount(*args):
    return subprocess.run(["mount", *args], capture_output=True, text=True, timeout=30).returncode == 0


@contextlib.contextmanager
def _condition(setup, work, case):
    """Create a case's special condition in ``work``; yields the preexec function for the child (or None)."""
    if setup is None:
        yield None
    elif setup == "readonly-out":
        ro = work / "ro"
        ro.mkdir()
        if os.geteuid() != 0:
            ro.chmod(0o555)
            try:
                yield None
            finally:
                ro.chmod(0o755)
        else:  # root writes through mode bits: a read-only file system instead
            if shutil.which("mount") is None or not _mount("-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)):
                pytest.skip("cannot mount a read-only tmpfs here (root ignores mode bits)")
            try:
                yield None
            finally:
                _mount_off(ro)
    elif setup == "full-disk":
        full = work / "full"
        full.mkdir()
        if shutil.which("mount") is None or not _mount("-t", "tmpfs", "-o", "size=256k", "tmpfs", str(full)):
            pytest.skip("cannot mount a small tmpfs here (needs root): a full disk cannot be made")
        try:
            yield None
        finally:
            _mount_off(full)
    elif setup == "full-disk-filled":  # a 256 KiB file system with ~8 KiB left, the case's full_files on it
        full = work / "full"
        full.mkdir()
        if shutil.which("mount") is None or not _mount("-t", "tmpfs", "-o", "size=256k", "tmpfs", str(full)):
            pytest.skip("cannot mount a small tmpfs here (needs root): a full disk cannot be made")
        try:
            for rel, content in case.get("full_files", {}).items():
                (work / rel).parent.mkdir(parents=True, exist_ok=True)
                (work / rel).write_bytes(content if isinstance(content, bytes) else content.encode())
            free = shutil.disk_usage(full).free
            (full / "filler").write_bytes(b"\0" * max(free - 8 * 1024, 0))
            yield None
        finally:
            _mount_off(full)
    elif setup == "concurrent-run":  # a first `comanip run` into out, holding its lock while the case runs
        (work.parent / "tmp-first").mkdir()
        env = dict(os.environ, TMPDIR=str(work.parent / "tmp-first"))
        first = subprocess.Popen([*COMANIP, "run", "--mode", "es", "--stop-time", "60", "--no-plots", "--out", "out"],
                                 cwd=work, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                 stdin=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 120
            while not (work / "out" / ".comanip.lock").exists() or not (work / "out" / ".comanip.lock").read_text():
                assert first.poll() is None and time.monotonic() < deadline, "the first run never locked out"
                time.sleep(0.1)
            case["first_pid"] = first.pid
            yield None
        finally:
            first.send_signal(signal.SIGINT)
            first.wait(timeout=120)
            for p in (work / "out").iterdir():  # the first run's own results: not the case's to judge
                p.unlink()
            (work / "out").rmdir()
    elif setup == "file-size-limit":
        def limit():
            resource.setrlimit(resource.RLIMIT_FSIZE, (512 * 1024, 512 * 1024))  # Python ignores SIGXFSZ: EFBIG

        yield limit
    else:
        raise AssertionError(f"unknown setup {setup!r}")


def _mount_off(path):
    subprocess.run(["umount", str(path)], capture_output=True, timeout=30)


def _tree(root):
    return {p.relative_to(root).as_posix() for p in root.rglob("*")}


def _contents(root):
    """{relative path: what it is}: a regular file's bytes, a link's target, else its kind (never opens a FIFO)."""
    out = {}
    for p in root.rglob("*"):
        st = p.lstat()
        if stat.S_ISLNK(st.st_mode):
            out[p.relative_to(root).as_posix()] = ("link", os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            out[p.relative_to(root).as_posix()] = ("file", p.read_bytes())
        else:
            out[p.relative_to(root).as_posix()] = ("kind", stat.S_IFMT(st.st_mode))
    return out


def _under(path, roots):
    return any(path == r or path.startswith(r + "/") for r in roots)



def run_case(case, tmp_path):
    """Run one case of cli_cases.CASES in a fresh folder under ``tmp_path`` and assert the gallery's promises."""
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    for rel, content in case.get("files", {}).items():
        path = work / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if rel.endswith("/keep") and content == "":
            continue  # only the folder
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
    for rel, target in case.get("links", {}).items():
        (work / rel).parent.mkdir(parents=True, exist_ok=True)
        os.symlink(target, work / rel)
    for rel in case.get("fifos", ()):
        (work / rel).parent.mkdir(parents=True, exist_ok=True)
        os.mkfifo(work / rel)
    for rel, (major, minor) in case.get("devices", {}).items():  # character devices (root only)
        (work / rel).parent.mkdir(parents=True, exist_ok=True)
        try:
            os.mknod(work / rel, 0o666 | stat.S_IFCHR, os.makedev(major, minor))
        except PermissionError:
            pytest.skip("cannot make a device node here (needs root)")
    for rel, count in case.get("planted_links", {}).items():  # links at the names a predictable temporary had
        last = int(Path("/proc/sys/kernel/ns_last_pid").read_text()) if Path("/proc/sys/kernel/ns_last_pid").exists() \
            else 1000
        (work / rel).parent.mkdir(parents=True, exist_ok=True)
        for pid in range(last + 1, last + 1 + count):
            os.symlink("../victim.txt", work / f"{rel}{pid}")
    env = dict(os.environ, TMPDIR=str(tmp),
               PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p))
    with _condition(case.get("setup"), work, case) as preexec:
        before, kept = _tree(work), _contents(work)
        proc = subprocess.run([*COMANIP, *case["argv"]], cwd=work, env=env, capture_output=True, text=True,
                              timeout=300, preexec_fn=preexec, stdin=subprocess.DEVNULL)
        after, now = _tree(work), _contents(work)
        for rel in case["absent"]:
            assert not (work / rel).exists(), f"{rel} exists"
        results = [work / p for p in after if p.endswith((".csv", "metrics.json")) and p not in before]
        claims = [json.loads(p.read_text()).get("provenance", {}).get("status") for p in results
                  if p.name == "metrics.json"]
    err = proc.stderr
    lines = [line for line in err.splitlines() if line.strip()]
    assert proc.returncode == case["status"], err
    assert "Traceback" not in err, err
    if case["status"] == 0:  # a run that must succeed beside the user's files: its own lines on stdout
        assert not lines, err
        for word in case["words"]:
            assert word in proc.stdout, (word, proc.stdout)
    else:
        notes = tuple(case.get("notes", ()))  # progress lines a command prints before its error (the sweep's)
        lines = [line for line in lines if not (notes and line.startswith(notes))]
        assert len(lines) == 1, err
        for word in case["words"]:
            word = word.format(first_pid=case.get("first_pid"))
            assert word in lines[0], (word, lines[0])
    # every file that was there before (the user's, all of them) is still there, unchanged
    changed = sorted(rel for rel, what in kept.items() if now.get(rel) != what)
    assert not changed, f"deleted or changed: {changed}"
    stray = sorted(p for p in after - before if not _under(p, OUTPUT_ROOTS + tuple(case.get("outputs", ()))))
    assert not stray, f"written outside the output folder: {stray}"
    assert not list(tmp.iterdir()), f"left in TMPDIR: {sorted(p.name for p in tmp.iterdir())}"
    if case["status"] != 0:
        complete_csv = [p for p in results if p.suffix == ".csv" and not p.name.endswith(".partial.csv")]
        assert not complete_csv and "complete" not in claims, (complete_csv, claims)
