"""The output folder of `comanip run` (orchestrator/cli/outputs.py) and atomic writes, in process."""

import errno
import json

import pytest
from comanip.orchestrator.cli.outputs import KNOWN_NAMES, OutputFolder, WriteFailed, partial_name
from comanip.orchestrator.errors import UserError
from comanip.orchestrator.files import write_atomic


def test_partial_name():
    assert partial_name("es.csv") == "es.partial.csv" and partial_name("mine.dat") == "mine.partial.dat"


def test_begin_removes_the_previous_runs_files_and_nothing_else(tmp_path):
    for name in ("es.csv", "baseline.csv", "fig6_estimation.png", "mine.csv", "mine.partial.csv", "notes.txt"):
        (tmp_path / name).write_text("old")
    (tmp_path / "metrics.json").write_text(json.dumps({"provenance": {"files": ["mine.csv", "../escape.txt",
                                                                                "/etc/passwd"]}}))
    (tmp_path.parent / "escape.txt").write_text("outside")
    out = OutputFolder(tmp_path)
    out.begin()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.partial.csv", "notes.txt"]  # not listed: kept
    assert (tmp_path.parent / "escape.txt").exists()  # only plain names inside the folder are removed
    (tmp_path / "es.csv").write_text("new")
    out.begin()  # once per run
    assert (tmp_path / "es.csv").read_text() == "new"
    assert "metrics.json" in KNOWN_NAMES and "baseline.partial.csv" in KNOWN_NAMES


def test_a_failed_write_removes_this_runs_files_and_leaves_no_temporary(tmp_path, monkeypatch):
    out = OutputFolder(tmp_path)
    out.create()
    out.write("es.csv", "time\n0.0\n")
    out.write("metrics.json", "{}\n")
    real_open = open

    def full_disk(path, mode="r", *args, **kwargs):
        f = real_open(path, mode, *args, **kwargs)
        if "w" in mode:
            f.close()
            raise OSError(errno.ENOSPC, "No space left on device")
        return f

    monkeypatch.setattr("builtins.open", full_disk)
    with pytest.raises(WriteFailed, match=r"baseline\.csv: cannot write: No space left on device \(this run's "
                                          r"files were removed\)"):
        out.write("baseline.csv", "time\n0.0\n")
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []  # no es.csv, no metrics.json, no baseline.csv.tmp-PID


def test_write_atomic_removes_its_temporary_on_failure(tmp_path):
    (tmp_path / "target").mkdir()  # os.replace onto a folder fails
    with pytest.raises(OSError):
        write_atomic(tmp_path / "target", "text")
    assert [p.name for p in tmp_path.iterdir()] == ["target"]
    write_atomic(tmp_path / "b.png", b"\x89PNG")
    assert (tmp_path / "b.png").read_bytes() == b"\x89PNG"


def test_check_and_create_refuse_what_cannot_hold_results(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(UserError, match="--out .*afile: is a file, not a folder"):
        OutputFolder(tmp_path / "afile").check()
    with pytest.raises(UserError, match="afile is a file, not a folder"):
        OutputFolder(tmp_path / "afile" / "below").check()
    out = OutputFolder(tmp_path / "new" / "deeper")
    out.check()
    out.create()
    out.abandon()  # nothing written: the folders it made go again
    assert not (tmp_path / "new").exists()
