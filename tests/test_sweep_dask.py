"""comanip sweep on Dask: a real LocalCluster of 2 workers, a scheduler and a worker started as processes,
resume after a killed run, SIGTERM, a lost worker, recycled workers.

Every cluster is on loopback, started by the test or the command, and stopped also on failure (the command
closes its LocalCluster; the processes started here are killed by process group in finalizers).  The tests
wait for observable events (a file, a journal's rows, a worker registering), each bounded in time.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from comanip.orchestrator.sweep.worker import FAULTS_ENV

from tests.optional import import_optional


@pytest.fixture(scope="module", autouse=True)
def _prerequisites():
    import_optional("distributed", "pip install 'comanip[sweep]' (dask[distributed])")
    import_optional("pyarrow", "pip install 'comanip[sweep]' (pyarrow)")


def _pq():
    import pyarrow.parquet

    return pyarrow.parquet


ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}

# Through the real FMUs: the paper's controller (delay_steps 0) in a Jacobi loop at a constant 10 kg
# diverges within 0.04 s; told the delay (1) it does not; T0 = 0.02 s > T is refused (a failed point).
FMU_SPEC = """
scheme = "jacobi"
stop_time = 0.1

[fixed]
"Plant.m_delta" = 0.0
"Plant.m_final" = 10.0

[[axis]]
name = "Controller.delay_steps"
values = [0, 1]

[[axis]]
name = "Controller.T0"
values = [0.005, 0.004, 0.02]
"""

# In-process, for the tests about the machinery: 8 quick points.
QUICK_SPEC = """
stop_time = 0.2

[[axis]]
name = "Plant.m_final"
values = [10.0, 20.0, 30.0, 40.0]

[[axis]]
name = "Human.K"
values = [400.0, 500.0]
"""


def _rows(table):
    return {r["point"]: r for r in _pq().read_table(table).to_pylist()}


def _wait_for(predicate, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"timed out after {timeout} s waiting for {what}")


def _journal_rows(path):
    if not path.exists():
        return 0
    lines = [x for x in path.read_text().split("\n") if x.strip()]
    return max(0, len(lines) - 1)


def _kill_group(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait(timeout=30)


def _sweep(*args, env=None):
    """``comanip sweep ARGS`` in a child process (its Dask client and cluster never live in pytest's process):
    (exit status, stdout, stderr)."""
    proc = subprocess.run([sys.executable, "-m", "comanip", "sweep", *map(str, args)], env=env or ENV,
                          capture_output=True, text=True, timeout=900, start_new_session=True)
    return proc.returncode, proc.stdout, proc.stderr


def _group_gone(pgid):
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.fixture(scope="module")
def fmu_sweep(tmp_path_factory, fmus):
    """The FMU sweep on a LocalCluster of 2 worker processes (the command starts and stops it)."""
    folder = tmp_path_factory.mktemp("sweep_local")
    spec = folder / "delay.toml"
    spec.write_text(FMU_SPEC)
    table = folder / "delay.parquet"
    status, _, err = _sweep(spec, "--out", table, "--workers", "2", "--csv", "--no-progress")
    assert "Traceback" not in err, err
    return spec, table, status


@pytest.mark.slow
def test_a_local_cluster_of_two_workers_runs_every_point_through_the_fmus(fmu_sweep):
    spec, table, status = fmu_sweep
    assert status == 1  # the refused T0 is a failed point: recorded, not hidden
    rows = _rows(table)
    assert sorted(rows) == list(range(6))
    by = {(r["Controller.delay_steps"], r["Controller.T0"]): r for r in rows.values()}
    for t0 in (0.005, 0.004):
        ok, diverged = by[(1, t0)], by[(0, t0)]
        assert ok["status"] == "ok" and ok["message"] == "" and ok["t_end_s"] == pytest.approx(0.1)
        assert 2.5 < ok["amplification_commanded_x"] < 3.5 and ok["peak_F_H_x"] > 0
        assert diverged["status"] == "diverged" and "(estimator diverged)" in diverged["message"]
        assert "Controller: fmi2DoStep at t = " in diverged["message"] and diverged["t_end_s"] < 0.1
        assert diverged["amplification_commanded_x"] is None
    for d in (0, 1):
        failed = by[(d, 0.02)]
        assert failed["status"] == "failed" and failed["attempts"] == 2 and "T0 = 0.02" in failed["message"]
    assert len({r["worker_pid"] for r in rows.values()}) == 2  # both workers took points
    assert all(r["wall_s"] > 0 and r["worker"].startswith("tcp://127.0.0.1:") for r in rows.values())
    meta = json.loads(_pq().read_schema(table).metadata[b"comanip.sweep"])
    assert meta["axes"] == ["Controller.delay_steps", "Controller.T0"] and meta["points"] == 6
    assert meta["settings"]["scheme"] == "jacobi" and meta["fixed"] == {"Plant.m_delta": 0.0, "Plant.m_final": 10.0}
    csv_text = table.with_suffix(".csv").read_text().splitlines()
    assert len(csv_text) == 7 and csv_text[0].startswith('"point","Controller.delay_steps","Controller.T0"')
    assert not table.with_name("delay.partial.jsonl").exists()  # the journal goes once the table is complete


def _start_cluster(folder, procs, workers=1, env=None):
    """`dask scheduler` and `dask worker` (``workers`` processes of 1 thread, each with its nanny) as processes on
    loopback, appended to ``procs`` (the caller kills them); returns the scheduler's address."""
    scheduler_file = folder / "scheduler.json"
    procs.append(subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
         "--no-dashboard", "--scheduler-file", str(scheduler_file)],
        env=ENV, start_new_session=True, stdout=subprocess.DEVNULL, stderr=folder.joinpath("s.log").open("w")))
    _wait_for(lambda: scheduler_file.exists() and scheduler_file.stat().st_size > 0, 60, "the scheduler file")
    address = json.loads(scheduler_file.read_text())["address"]
    procs.append(subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", str(workers),
         "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(folder / "w")],
        env=env or ENV, start_new_session=True, stdout=subprocess.DEVNULL, stderr=folder.joinpath("w.log").open("w")))
    from distributed import Client

    with Client(address, timeout=30) as c:
        c.wait_for_workers(workers, timeout=90)
    return address


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and one worker (with its nanny) as processes on loopback; killed afterwards."""
    procs = []
    try:
        yield _start_cluster(tmp_path, procs)
    finally:
        for p in reversed(procs):
            _kill_group(p)


@pytest.mark.slow
def test_the_same_sweep_runs_unchanged_on_an_existing_cluster_and_recycles_its_worker(fmu_sweep, dask_cluster,
                                                                                       tmp_path):
    spec, local_table, _ = fmu_sweep
    table = tmp_path / "remote.parquet"
    status, _, err = _sweep(spec, "--out", table, "--scheduler", dask_cluster, "--recycle-after", "2", "--no-progress")
    assert status == 1, err
    local, remote = _rows(local_table), _rows(table)
    assert sorted(remote) == sorted(local)
    skip = {"wall_s", "worker", "worker_pid", "worker_points", "wall_time_s", "real_time_factor"}
    for k in local:
        assert {c: v for c, v in remote[k].items() if c not in skip} == \
               {c: v for c, v in local[k].items() if c not in skip}, k  # the same numbers, bit for bit
    # one worker; its nanny restarted it after every 2 points: 3 worker processes took the 6 points (the failed
    # ones twice), and none took more than 2
    pids = [r["worker_pid"] for r in remote.values()]
    assert len(set(pids)) >= 3 and max(r["worker_points"] for r in remote.values()) <= 2


def _spawn_sweep(spec, table, *extra, faults=None, in_process=True, env=None):
    env = dict(env or ENV)
    if faults:
        env[FAULTS_ENV] = json.dumps(faults)
    return subprocess.Popen([sys.executable, "-m", "comanip", "sweep", str(spec), "--out", str(table),
                             *(["--in-process"] if in_process else []), "--no-progress", *extra],
                            env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture
def spawned():
    procs = []
    yield procs
    for p in procs:
        _kill_group(p)


@pytest.mark.slow
def test_a_killed_sweep_resumes_from_its_journal_and_computes_only_what_is_missing(tmp_path, spawned):
    spec = tmp_path / "quick.toml"
    spec.write_text(QUICK_SPEC)
    table = tmp_path / "quick.parquet"
    journal = tmp_path / "quick.partial.jsonl"
    # one worker; point 3 waits (for a file nobody writes) so the run is still going when it is killed
    proc = _spawn_sweep(spec, table, "--workers", "1", faults={"hold": [3, str(tmp_path / "never")]})
    spawned.append(proc)
    _wait_for(lambda: _journal_rows(journal) >= 3, 180, "3 points in the journal")
    os.killpg(proc.pid, signal.SIGKILL)  # the command and its cluster, with no chance to tidy up
    proc.wait(timeout=30)
    assert not table.exists()
    from comanip.orchestrator.sweep.table import read_journal

    _, before = read_journal(journal)
    assert sorted(r["point"] for r in before) == [0, 1, 2]
    # without --resume the journal is not overwritten
    status, out, err = _sweep(spec, "--out", table, "--in-process")
    assert status == 2 and "--resume computes what it lacks" in err, err
    status, out, err = _sweep(spec, "--out", table, "--in-process", "--resume", "--workers", "2", "--no-progress")
    assert status == 0, err
    assert "8 points, 5 to compute (3 already in the table)" in err
    assert "8 points: 8 stable, 0 unstable-predicted, 0 saturated, 0 growing, 0 diverged, 0 failed (5 computed" in out
    rows = _rows(table)
    assert sorted(rows) == list(range(8)) and not journal.exists()
    for r in before:  # the points finished before the kill were not computed again
        assert rows[r["point"]]["worker_pid"] == r["worker_pid"] and rows[r["point"]]["wall_s"] == r["wall_s"]
    # a complete table: --resume has nothing left to do
    status, out, err = _sweep(spec, "--out", table, "--in-process", "--resume", "--no-progress")
    assert status == 0 and "(nothing to compute)" in out, err


@pytest.mark.slow
def test_sigterm_stops_the_sweep_its_cluster_and_keeps_the_journal(tmp_path, spawned):
    spec = tmp_path / "quick.toml"
    spec.write_text(QUICK_SPEC)
    table = tmp_path / "quick.parquet"
    journal = tmp_path / "quick.partial.jsonl"
    proc = _spawn_sweep(spec, table, "--workers", "1", faults={"hold": [2, str(tmp_path / "never")]})
    spawned.append(proc)
    _wait_for(lambda: _journal_rows(journal) >= 2, 180, "2 points in the journal")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 143, err  # one rule in every command: SIGTERM 143, Ctrl-C 130
    assert "interrupted by SIGTERM; the points finished so far are in" in err and "--resume" in err
    assert "Traceback" not in err
    assert _journal_rows(journal) == 2 and not table.exists()
    _wait_for(lambda: _group_gone(proc.pid), 60, "the local cluster's processes to end")


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_sweep_leaves_no_temporary(fmus, tmp_path, spawned, signum):
    """issue 24, item 12: the workers' extracted FMUs and system folders, and Dask's scratch space, all go."""
    spec = tmp_path / "fmus.toml"
    spec.write_text('stop_time = 0.05\n[[axis]]\nname = "Plant.m_final"\nvalues = [10.0, 20.0, 30.0, 40.0]\n')
    private_tmp = tmp_path / "tmp"
    private_tmp.mkdir()
    journal = tmp_path / "fmus.partial.jsonl"
    proc = _spawn_sweep(spec, tmp_path / "fmus.parquet", "--workers", "1", in_process=False,
                        faults={"hold": [2, str(tmp_path / "never")]}, env=dict(ENV, TMPDIR=str(private_tmp)))
    spawned.append(proc)
    _wait_for(lambda: _journal_rows(journal) >= 2, 180, "2 points in the journal")
    assert list(private_tmp.rglob("comanip_fmu_*")) and list(private_tmp.rglob("dask-scratch-space"))  # in use
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=90)
    assert proc.returncode == 128 + signum and "Traceback" not in err, err
    _wait_for(lambda: _group_gone(proc.pid), 60, "the local cluster's processes to end")
    assert not list(private_tmp.iterdir()), sorted(p.name for p in private_tmp.rglob("*"))


@pytest.mark.slow
def test_a_complete_sweep_leaves_no_temporary(fmus, tmp_path):
    spec = tmp_path / "fmus.toml"
    spec.write_text('stop_time = 0.01\n[[axis]]\nname = "Plant.m_final"\nvalues = [10.0, 20.0]\n')
    private_tmp = tmp_path / "tmp"
    private_tmp.mkdir()
    status, out, err = _sweep(spec, "--out", tmp_path / "fmus.parquet", "--workers", "1", "--no-progress",
                              env=dict(ENV, TMPDIR=str(private_tmp)))
    assert status == 0, err
    assert not list(private_tmp.iterdir()), sorted(p.name for p in private_tmp.rglob("*"))  # no dask-scratch-space


@pytest.mark.slow
def test_a_lost_worker_loses_no_point_and_workers_are_recycled(tmp_path):
    spec = tmp_path / "quick.toml"
    spec.write_text(QUICK_SPEC)
    table = tmp_path / "quick.parquet"
    marker = tmp_path / "crashed"
    env = dict(ENV, **{FAULTS_ENV: json.dumps({"crash_once": [3, str(marker)]})})  # SIGKILLs its worker process
    status, out, err = _sweep(spec, "--out", table, "--in-process", "--workers", "2", "--recycle-after", "3",
                              "--no-progress", env=env)
    journal = tmp_path / "quick.partial.jsonl"
    assert status == 0, err + (journal.read_text() if journal.exists() else "")  # the failed points' messages
    rows = _rows(table)
    assert marker.exists()  # the worker that took point 3 died in it
    assert sorted(rows) == list(range(8)) and all(r["status"] == "ok" for r in rows.values())
    crashed_pid = int(marker.read_text())
    assert rows[3]["worker_pid"] != crashed_pid and rows[3]["attempts"] == 1  # lost, not failed: run again
    assert len({r["worker_pid"] for r in rows.values()}) >= 3  # replaced and recycled processes took points
    restarts = re.search(r"(\d+) recycled", out)
    assert restarts and int(restarts.group(1)) >= 1


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_no_point_and_changes_no_number(tmp_path, spawned):
    """issue 31, item 4: SIGKILL to the worker that runs a point (found through a client: the scheduler's
    processing, then the worker's pid): Dask re-runs what it held elsewhere; every point is in the table once,
    with the numbers of an undisturbed sweep."""
    from distributed import Client

    spec = tmp_path / "quick.toml"
    spec.write_text(QUICK_SPEC)
    undisturbed = tmp_path / "undisturbed.parquet"
    status, _, err = _sweep(spec, "--out", undisturbed, "--in-process", "--workers", "2", "--no-progress")
    assert status == 0, err
    release = tmp_path / "release"
    # point 3 waits for `release`, so that its worker is busy with it when it is killed
    address = _start_cluster(tmp_path, spawned, workers=2, env=dict(ENV, **{FAULTS_ENV: json.dumps(
        {"hold": [3, str(release)]})}))
    table = tmp_path / "killed.parquet"
    journal = tmp_path / "killed.partial.jsonl"
    proc = _spawn_sweep(spec, table, "--scheduler", address)
    spawned.append(proc)
    with Client(address, timeout=30) as client:
        def holder():
            return next((w for w, keys in client.processing().items()
                         if any(str(k).startswith("comanip-point-3-") for k in keys)), None)

        busy = _wait_for(lambda: _journal_rows(journal) >= 2 and holder(), 180, "point 3 running on a worker")
        victim = client.run(os.getpid, workers=[busy])[busy]  # answered by its event loop, beside the busy thread
        os.kill(victim, signal.SIGKILL)
        _wait_for(lambda: busy not in client.scheduler_info()["workers"], 60, "the scheduler to see it gone")
    release.write_text("")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    rows, expected = _rows(table), _rows(undisturbed)
    assert sorted(rows) == list(range(8)) == sorted(expected)  # every point, once
    assert rows[3]["worker_pid"] != victim and rows[3]["attempts"] == 1  # lost, not failed: run again elsewhere
    skip = {"wall_s", "worker", "worker_pid", "worker_points", "wall_time_s", "real_time_factor"}
    for k in rows:
        assert {c: v for c, v in rows[k].items() if c not in skip} == \
               {c: v for c, v in expected[k].items() if c not in skip}, k  # the same numbers, bit for bit
