"""A sweep stopped while its local cluster starts (issue 31, item 7): one line, exit 130, nothing left behind.

Stopped 3.5-4.2 s after its start (the nannies starting), a sweep printed 30-51 lines of "Exception ignored
in atexit callback ... AssertionError: Status.init" and "Nanny failed to start"; stopped ~1 s after its start
(inside an import), the signal was lost and the sweep ran to its end.  Here Ctrl-C comes at moments spread
over the start-up, and each time: exit status 130, the sweep's own lines only (no traceback, no Dask
noise), no table or journal, and the cluster's scratch folder (in TMPDIR) removed.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")

REPO = Path(__file__).resolve().parents[1]
SPEC = 'stop_time = 20.0\n[[axis]]\nname = "Plant.m_final"\nvalues = [5.0, 10.0]\n'  # points of ~40 s each
MOMENTS_S = (0.3, 1.0, 2.0, 3.0, 3.5, 4.2, 5.5)  # after the command's start


@pytest.mark.parametrize("after", MOMENTS_S, ids=[f"{t}s" for t in MOMENTS_S])
def test_a_sweep_stopped_while_its_cluster_starts_says_one_line(fmus, tmp_path, after):
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    (work / "s.toml").write_text(SPEC)
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=os.pathsep.join(
        p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p))
    proc = subprocess.Popen([sys.executable, "-m", "comanip", "sweep", "s.toml", "--workers", "2", "--no-progress",
                             "--out", "out/t.parquet"], cwd=work, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    time.sleep(after)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 130, err
    lines = [line for line in err.splitlines() if line.strip()]
    stopped = ("comanip sweep: interrupted by SIGINT", "comanip: interrupted by SIGINT")  # latter: still loading
    assert lines and lines[-1].startswith(stopped), err
    assert all(line.startswith("sweep: ") for line in lines[:-1]), err  # its own progress lines, nothing of Dask's
    assert "Traceback" not in err and "Exception ignored" not in err and "Nanny" not in err, err
    assert sorted(p.name for p in work.iterdir()) == sorted(["s.toml"] + (["out"] if (work / "out").exists() else []))
    # stopped before its first point began: nothing in out/; once the cluster is up (on an idle machine, before the
    # later moments) the sweep has begun and keeps its journal, to be resumed, and nothing else
    left = sorted(p.name for p in (work / "out").iterdir()) if (work / "out").exists() else []
    assert left in ([], ["t.partial.jsonl"]), left
    if left:
        import json

        with open(work / "out" / "t.partial.jsonl") as f:
            assert isinstance(json.loads(f.readline()), dict)  # a journal: its header line
    assert list(tmp.iterdir()) == [], sorted(p.name for p in tmp.iterdir())
