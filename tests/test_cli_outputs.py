"""The output folder of `comanip run` (orchestrator/session/outputs.py) and atomic writes, in process."""

import errno
import json
import os

import pytest
from comanip.orchestrator.errors import UserError
from comanip.orchestrator.files import write_atomic
from comanip.orchestrator.session.outputs import OutputFolder, WriteFailed, file_record, partial_name


def test_partial_name():
    assert partial_name("es.csv") == "es.partial.csv" and partial_name("mine.dat") == "mine.partial.dat"


def _previous_run(folder, files, listed):
    """A folder as a previous comanip run left it: ``files`` {name: text}; its metrics.json lists ``listed``
    (a name: its true record; (name, text): the record of other contents; a plain string entry for 'old:name')."""
    for name, text in files.items():
        (folder / name).write_text(text)
    records = []
    for entry in listed:
        if isinstance(entry, tuple):
            records.append(file_record(entry[0], entry[1].encode()))
        elif entry.startswith("old:"):
            records.append(entry[4:])  # an older comanip's record: names only
        else:
            records.append(file_record(entry, (folder / entry).read_bytes()))
    doc = {"provenance": {"run_id": "0" * 32, "status": "complete", "comanip": {"version": "0.1.0"},
                          "files": records}}
    (folder / "metrics.json").write_text(json.dumps(doc))


def _record(status):
    return json.dumps({"provenance": {"run_id": "1" * 32, "status": status, "comanip": {}, "files": []}})


def test_a_run_replaces_only_the_previous_runs_files_it_can_prove_and_only_when_it_commits(tmp_path):
    _previous_run(tmp_path, {"es.csv": "ours", "baseline.csv": "edited since", "fig6_estimation.png": "old",
                             "mine.csv": "the user's", "notes.txt": "the user's"},
                  ["es.csv", ("baseline.csv", "as written"), "old:fig6_estimation.png", ("../escape.txt", "outside"),
                   ("/etc/passwd", "")])
    (tmp_path.parent / "escape.txt").write_text("outside")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    out = OutputFolder(tmp_path)
    out.claim(["es.csv", "es.partial.csv"])
    out.create()
    out.begin()
    out.write("es.csv", "new")
    out.write("metrics.json", _record("running"))
    # nothing is in place before the record says the run is over: the previous run's results are as they were
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if not p.name.startswith(".")} == before
    out.write("metrics.json", _record("complete"))
    out.abandon()
    # es.csv: listed with its size and SHA-256, unchanged: replaced; the rest stays
    assert sorted(p.name for p in tmp_path.iterdir()) == ["baseline.csv", "es.csv", "fig6_estimation.png",
                                                          "metrics.json", "mine.csv", "notes.txt"]
    assert (tmp_path.parent / "escape.txt").exists()  # only plain names inside the folder
    assert (tmp_path / "es.csv").read_text() == "new"
    assert out.file_records() == [file_record("es.csv", b"new")]
    assert json.loads((tmp_path / "metrics.json").read_text())["provenance"]["status"] == "complete"


def test_a_full_disk_keeps_the_previous_complete_results(tmp_path, monkeypatch):
    _previous_run(tmp_path, {"es.csv": "ours", "baseline.csv": "ours too"}, ["es.csv", "baseline.csv"])
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    out = OutputFolder(tmp_path)
    out.claim(["es.csv", "baseline.csv"])
    out.create()
    out.write("metrics.json", _record("running"))
    out.write("es.csv", "new")

    def full_disk(pieces):
        yield b"time\n"
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(WriteFailed, match=r"baseline\.csv: cannot write: No space left on device"):
        out.write("baseline.csv", full_disk(None))
    out.abandon()
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # no temporary, nothing replaced


def test_a_second_writer_of_a_folder_is_refused_naming_the_first(tmp_path):
    first = OutputFolder(tmp_path)
    first.create()
    second = OutputFolder(tmp_path)
    with pytest.raises(UserError, match=f"another comanip \\(PID {os.getpid()}\\) is writing there"):
        second.create()
    first.abandon()
    second.create()  # free again: the lock file went with the first
    second.abandon()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("claimed, why", [
    ("baseline.csv", "is not a file of the previous comanip run"),  # edited since the run wrote it
    ("fig6_estimation.png", "is not a file of the previous comanip run"),  # an older record: no hash
    ("mine.csv", "is not a file of the previous comanip run"),  # never comanip's
])
def test_claim_refuses_to_replace_what_it_cannot_prove(tmp_path, claimed, why):
    _previous_run(tmp_path, {"baseline.csv": "edited", "fig6_estimation.png": "old", "mine.csv": "the user's"},
                  [("baseline.csv", "as written"), "old:fig6_estimation.png"])
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(UserError, match=f"{claimed} {why}.*comanip does not replace it"):
        OutputFolder(tmp_path).claim([claimed])
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_a_metrics_json_that_is_not_comanips_is_never_replaced(tmp_path):
    (tmp_path / "thesis.tex").write_text("years of work")
    (tmp_path / "metrics.json").write_text('{"provenance": {"files": ["thesis.tex"]}}')  # issue 24, item 1
    with pytest.raises(UserError, match=r"metrics\.json is not the record of a comanip run"):
        OutputFolder(tmp_path).claim(["es.csv"])
    out = OutputFolder(tmp_path)
    with pytest.raises(UserError, match="not the record of a comanip run"):
        out.begin()  # also without claim()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json", "thesis.tex"]


@pytest.mark.parametrize("make, kind", [
    (lambda p: os.mkfifo(p), "a FIFO"),  # a FIFO hung the run (issue 24, item 4)
    (lambda p: os.symlink("/dev/zero", p), "a symbolic link"),  # /dev/zero grew the process to 23.5 GB
    (lambda p: p.mkdir(), "a folder"),
])
def test_a_metrics_json_that_is_not_a_regular_file_is_not_read(tmp_path, make, kind):
    make(tmp_path / "metrics.json")
    with pytest.raises(UserError, match=f"metrics\\.json is {kind}, not a regular file"):
        OutputFolder(tmp_path).claim(["es.csv"])


def test_a_large_metrics_json_is_not_comanips(tmp_path, monkeypatch):
    monkeypatch.setattr("comanip.orchestrator.session.outputs.MAX_RECORD_BYTES", 100)
    (tmp_path / "metrics.json").write_text(json.dumps({"x": "y" * 200}))
    with pytest.raises(UserError, match="is larger than"):
        OutputFolder(tmp_path).claim([])


def test_claim_refuses_an_output_that_is_an_input(tmp_path):
    (tmp_path / "p.ssv").write_text("<ssv/>")
    with pytest.raises(UserError, match=r"p\.ssv is this run's input \(--ssv p\.ssv\)"):
        OutputFolder(tmp_path, "--output-file", tmp_path / "p.ssv").claim(["p.ssv"], [("--ssv p.ssv",
                                                                                       tmp_path / "p.ssv")])
    assert (tmp_path / "p.ssv").read_text() == "<ssv/>"


def test_a_name_that_appears_during_the_run_is_not_replaced(tmp_path):
    out = OutputFolder(tmp_path)
    out.claim(["es.csv"])
    out.create()
    out.begin()
    out.write("metrics.json", _record("running"))
    (tmp_path / "es.csv").write_text("the user's, made meanwhile")
    with pytest.raises(WriteFailed, match="appeared during the run"):
        out.write("es.csv", "time\n0.0\n")
    out.abandon()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["es.csv"]  # this run's metrics.json went, not theirs
    assert (tmp_path / "es.csv").read_text() == "the user's, made meanwhile"


def test_a_name_that_appears_before_the_commit_is_not_replaced(tmp_path):
    out = OutputFolder(tmp_path)
    out.claim(["es.csv"])
    out.create()
    out.write("es.csv", "time\n0.0\n")
    (tmp_path / "es.csv").write_text("the user's, made meanwhile")
    with pytest.raises(WriteFailed, match="appeared during the run"):
        out.write("metrics.json", _record("complete"))
    out.abandon()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["es.csv"]
    assert (tmp_path / "es.csv").read_text() == "the user's, made meanwhile"


def test_write_atomic_removes_its_temporary_on_failure(tmp_path):
    def failing(f):
        f.write(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError, match="No space left") as caught:
        write_atomic(tmp_path / "target", failing)
    assert caught.value.filename == str(tmp_path / "target")  # named as the target, not the temporary
    assert list(tmp_path.iterdir()) == []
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
    for name, target in (("loop", "loop"), ("dangling", "nowhere")):  # issue 24, item 9: not "File exists"
        os.symlink(target, tmp_path / name)
        with pytest.raises(UserError, match="a symbolic link that leads nowhere"):
            OutputFolder(tmp_path / name).check()
        with pytest.raises(UserError, match=f"{name}: a symbolic link that leads nowhere"):
            OutputFolder(tmp_path / name / "below").check()


# ------------------------------------------------------------------ the one writer (orchestrator/files.py)

@pytest.mark.parametrize("make, kind", [
    (lambda p: os.symlink("elsewhere", p), "a symbolic link"),
    (lambda p: p.mkdir(), "a folder"),
    (lambda p: os.mkfifo(p), "a FIFO"),
])
def test_a_target_that_is_not_a_regular_file_is_never_replaced(tmp_path, make, kind):
    from comanip.orchestrator.files import WriteRefused

    target = tmp_path / "t.csv"
    make(target)
    with pytest.raises(WriteRefused, match=f"t.csv: is {kind}: comanip replaces only regular files"):
        write_atomic(target, "x", replace=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]  # no temporary left


def test_a_device_is_never_replaced():
    from comanip.orchestrator.files import WriteRefused

    with pytest.raises(WriteRefused, match="/dev/full: is a character device"):
        write_atomic("/dev/full", "x", replace=True)


def test_a_regular_file_is_replaced_only_if_provable_or_forced(tmp_path):
    from comanip.orchestrator.files import WriteRefused

    target = tmp_path / "mine.csv"
    target.write_text("the user's")
    with pytest.raises(WriteRefused, match="mine.csv: exists and is not a comanip table: comanip does not replace"):
        write_atomic(target, "x", replace=False, why="a comanip table")
    assert target.read_text() == "the user's"
    write_atomic(target, "ours", replace=False, provable=lambda p: p.read_text() == "the user's")
    assert target.read_text() == "ours"
    write_atomic(target, "forced", replace=True)
    assert target.read_text() == "forced"


def test_a_temporary_name_taken_by_a_planted_link_is_skipped_never_followed(tmp_path, monkeypatch):
    victim = tmp_path / "victim.txt"
    victim.write_text("outside")
    folder = tmp_path / "out"
    folder.mkdir()
    tokens = iter(["0" * 16, "1" * 16])
    monkeypatch.setattr("comanip.orchestrator.files.secrets.token_hex", lambda n: next(tokens))
    planted = folder / f".es.csv.{'0' * 16}.comanip-tmp"
    os.symlink(victim, planted)  # where the first temporary would go
    write_atomic(folder / "es.csv", "results")
    assert victim.read_text() == "outside" and os.readlink(planted) == str(victim)
    assert (folder / "es.csv").read_text() == "results" and not (folder / "es.csv").is_symlink()
    assert sorted(p.name for p in folder.iterdir()) == [planted.name, "es.csv"]


def test_temporary_names_are_unpredictable_and_beside_the_target(tmp_path):
    seen = []

    def spy(f):
        seen.extend(p.name for p in tmp_path.iterdir() if p.name != "a.csv")
        f.write(b"x")

    for _ in range(3):
        write_atomic(tmp_path / "a.csv", spy)
    assert len(set(seen)) == 3 and all(n.startswith(".a.csv.") and n.endswith(".comanip-tmp") for n in seen)
    assert not any(str(os.getpid()) in n for n in seen)  # not the PID: nothing another process can predict
    assert [p.name for p in tmp_path.iterdir()] == ["a.csv"]


def test_a_lock_file_of_the_users_is_not_taken(tmp_path):
    from comanip.orchestrator.files import LOCK_NAME, Lock, WriteRefused

    (tmp_path / LOCK_NAME).write_text("my notes")
    with pytest.raises(WriteRefused, match="not comanip's lock file"):
        Lock(tmp_path / LOCK_NAME).acquire()
    assert (tmp_path / LOCK_NAME).read_text() == "my notes"
    os.symlink("/dev/null", tmp_path / "link.lock")
    with pytest.raises(WriteRefused, match="is a symbolic link"):
        Lock(tmp_path / "link.lock").acquire()


def test_a_lock_left_by_a_killed_process_is_taken_over(tmp_path):
    from comanip.orchestrator.files import Lock

    (tmp_path / ".t.lock").write_text("999999\n")  # its holder is gone: the kernel released its flock
    with Lock(tmp_path / ".t.lock") as lock:
        assert (tmp_path / ".t.lock").read_text() == f"{os.getpid()}\n" and lock.fd is not None
    assert not (tmp_path / ".t.lock").exists()


def test_appending_never_goes_through_a_link(tmp_path):
    from comanip.orchestrator.files import WriteRefused, open_append

    (tmp_path / "victim").write_text("outside")
    os.symlink(tmp_path / "victim", tmp_path / "j.jsonl")
    with pytest.raises(WriteRefused, match="is a symbolic link"):
        open_append(tmp_path / "j.jsonl")
    with pytest.raises(WriteRefused, match="is a symbolic link"):
        open_append(tmp_path / "j.jsonl", header=b"{}\n")
    assert (tmp_path / "victim").read_text() == "outside"


@pytest.mark.parametrize("exc, status", [
    (OSError(errno.ENOSPC, "No space left on device", "t.parquet"), 2),
    (OSError(errno.EROFS, "Read-only file system", "ro/x"), 2),
    (RecursionError("maximum recursion depth exceeded"), 2),
    (UserError("--out x: bad"), 2),
    (KeyboardInterrupt(), 130),
    (RuntimeError("a bug"), None),
])
def test_one_exit_status_mapping(exc, status):
    from comanip.command import error_text, exit_status

    assert exit_status(exc) == status
    if isinstance(exc, OSError):
        assert error_text(exc) == f"{exc.filename}: {exc.strerror}"


def test_comanip_error_is_the_base_of_every_error_comanip_raises_on_purpose():
    from comanip.controller.controller import ControllerFault
    from comanip.controller.design.lmi import DesignInfeasible, SolverFailed
    from comanip.hil_link.comanip_v1 import LinkError
    from comanip.hil_link.comanip_v1 import Malformed as V1Malformed
    from comanip.hil_link.dcp.dcpx import DcpxError
    from comanip.hil_link.dcp.master import DcpError, DcpTimeout
    from comanip.hil_link.dcp.pdu import Malformed, PduTooLarge
    from comanip.orchestrator import errors, files
    from comanip.orchestrator.fmu_build import BuildError
    from comanip.orchestrator.hil.dcp_target import DcpxWriteError
    from comanip.orchestrator.session.outputs import WriteFailed
    from comanip.orchestrator.sweep.plot import PlotError
    from comanip.orchestrator.sweep.runner import SweepError
    from comanip.orchestrator.sweep.spec import SpecError
    from comanip.orchestrator.sweep.table import TableError
    from comanip.orchestrator.system.archive import UnsafeArchive
    from comanip.orchestrator.system.parameters import ParameterTypeError
    from comanip.orchestrator.system.ssd import SSPError
    from comanip.orchestrator.system.ssv import SpellingError, SSVError
    from comanip.orchestrator.system.xmlsafe import NotRegularFile, UnsafeXML
    from comanip.plant.errors import Error
    from comanip.plant.integrator import PlantDiverged
    from comanip.plant.validation import ParameterError, SingularJacobianError

    import comanip
    from comanip.command import exit_status

    assert comanip.Error is Error is errors.Error is errors.ComanipError
    kinds = [errors.UserError, errors.SimulationError, files.WriteRefused, files.Busy, WriteFailed, BuildError,
             PlotError, SweepError, SpecError, TableError, DcpxWriteError, UnsafeXML, NotRegularFile, SSPError,
             ParameterTypeError, UnsafeArchive, SSVError, SpellingError, PlantDiverged, ParameterError,
             SingularJacobianError, ControllerFault, SolverFailed, DesignInfeasible, V1Malformed, LinkError,
             DcpError, DcpTimeout, Malformed, PduTooLarge, DcpxError]
    assert len(set(kinds)) == 31
    for kind in kinds:
        assert issubclass(kind, Error), kind
    # each is still the standard kind it was: code that caught that keeps working
    assert issubclass(ParameterError, ValueError) and issubclass(PlantDiverged, ArithmeticError)
    assert issubclass(DcpxWriteError, OSError) and issubclass(SweepError, RuntimeError)
    assert exit_status(ParameterError("Plant.l1", -1.0, "> 0")) == 2 and exit_status(SweepError("no workers")) == 1
    assert not issubclass(errors.Interrupted, Error)  # a stop is not an error: `except Exception` never takes it


def test_a_table_replaces_only_its_own_csv(tmp_path):
    pytest.importorskip("pyarrow")
    from comanip.orchestrator.files import WriteRefused
    from comanip.orchestrator.sweep.table import csv_of_table, is_table, write_table

    rows = [{"point": 0, "status": "ok", "x": 1.0}]
    meta = {"fingerprint": "f", "axes": ["x"], "inputs": ["x"]}
    table, csv = tmp_path / "t.parquet", tmp_path / "t.csv"
    write_table(table, rows, meta, csv=csv)
    assert is_table(table) and csv_of_table(table, csv)  # the table lists its CSV: size and SHA-256
    csv.write_text("the user's edit")
    assert not csv_of_table(table, csv)
    with pytest.raises(WriteRefused, match="t.csv: exists and is not the CSV of a comanip table"):
        write_table(table, rows, meta, csv=csv, replace_csv=csv_of_table(table, csv))
    assert csv.read_text() == "the user's edit"
    (tmp_path / "thesis.parquet").write_text("years of work")
    with pytest.raises(WriteRefused, match="thesis.parquet: exists and is not a comanip sweep table"):
        write_table(tmp_path / "thesis.parquet", rows, meta)
    assert (tmp_path / "thesis.parquet").read_text() == "years of work"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv", "t.parquet", "thesis.parquet"]
