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
import stat
import subprocess
import sys
from pathlib import Path

import pytest  # noqa: F401 - skips in _condition

REPO = Path(__file__).resolve().parents[2]
COMANIP = [sys.executable, "-m", "comanip"]
OUTPUT_ROOTS = ("out", "ro/out", "full/out")  # where a case's run may write


def _mount(*args):
    return subprocess.run(["mount", *args], capture_output=True, text=True, timeout=30).returncode == 0


@contextlib.contextmanager
def _condition(setup, work):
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
    env = dict(os.environ, TMPDIR=str(tmp),
               PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p))
    with _condition(case.get("setup"), work) as preexec:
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
        assert len(lines) == 1, err
        for word in case["words"]:
            assert word in lines[0], (word, lines[0])
    # every file that was there before (the user's, all of them) is still there, unchanged
    changed = sorted(rel for rel, what in kept.items() if now.get(rel) != what)
    assert not changed, f"deleted or changed: {changed}"
    stray = sorted(p for p in after - before if not _under(p, OUTPUT_ROOTS))
    assert not stray, f"written outside the output folder: {stray}"
    assert not list(tmp.iterdir()), f"left in TMPDIR: {sorted(p.name for p in tmp.iterdir())}"
    if case["status"] != 0:
        complete_csv = [p for p in results if p.suffix == ".csv" and not p.name.endswith(".partial.csv")]
        assert not complete_csv and "complete" not in claims, (complete_csv, claims)
