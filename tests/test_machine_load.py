"""The machine's load around a paced run and the note of a late one (orchestrator/cosim/machine_load.py)."""

import os

import pytest
from comanip.orchestrator.cosim.machine_load import LATE_BY, MachineLoad, late_note

H = 1e-4
BUSY = {"cpus": 2, "load_average_before": [3.5, 2.0, 1.0], "load_average_after": [4.25, 2.5, 1.0], "cpus_busy": 1.9,
        "cpus_busy_this_process": 1.0}


def paced(p99, factor=1.0):
    return {"steps": 20000, "lateness_p99_s": p99, "lateness_max_s": 2e-3, "real_time_factor": factor}


def test_no_note_while_the_99th_percentile_is_within_a_tenth_of_h():
    assert late_note(paced(LATE_BY * H), H, BUSY) is None
    assert late_note(paced(0.0), H, BUSY) is None
    assert late_note({"steps": 0, "lateness_p99_s": None}, H, BUSY) is None  # no step ran


def test_a_late_run_is_noted_with_the_load_and_the_cause():
    note = late_note(paced(LATE_BY * H * 1.01), H, BUSY)
    assert note.startswith("more than 1% of the 20000 steps started more than 10% of h = 10 us late "
                           "(p99 lateness 10.1 us, max 2.0 ms; load average 3.50 before the run, 4.25 after; "
                           "1.9 of 2 CPUs busy during it, 1.0 of them this run): other processes kept 0.9 CPUs busy")
    idle = {**BUSY, "cpus_busy": 1.1}  # the others idle: the steps themselves are too slow
    assert "its steps take longer than h on this machine (real-time factor 0.40)" in late_note(paced(5e-3, 0.4), H,
                                                                                               idle)
    unknown = {**BUSY, "cpus_busy": None, "cpus_busy_this_process": None, "load_average_before": None}
    note = late_note({**paced(5e-3), "lateness_max_s": 2.5}, H, unknown)
    assert "(p99 lateness 5.0 ms, max 2.50 s;" in note
    assert "load average - before the run, 4.25 after)" in note and "the loop was not scheduled in time" in note


def test_the_machine_load_of_a_busy_second_has_this_process_in_it():
    load = MachineLoad()
    end = os.times().user + os.times().system + 0.2
    while os.times().user + os.times().system < end:  # 0.2 s of this process's CPU time
        pass
    seen = load.finish()
    assert seen["cpus"] == os.cpu_count()
    assert len(seen["load_average_before"]) == 3 and len(seen["load_average_after"]) == 3
    if os.path.exists("/proc/stat"):  # Linux: the CPUs busy during it, this process's share among them
        assert 0.0 < seen["cpus_busy_this_process"] <= seen["cpus_busy"] + 0.15 <= os.cpu_count() + 0.15, seen
    else:
        assert seen["cpus_busy"] is None


@pytest.mark.parametrize("line", ["cpu", "cpu 1 2 3", "intr 1 2 3 4 5", ""])
def test_a_proc_stat_without_the_cpu_line_gives_no_figure(tmp_path, line):
    from comanip.orchestrator.cosim.machine_load import _cpu_jiffies

    stat = tmp_path / "stat"
    stat.write_text(line + "\n")
    assert _cpu_jiffies(stat) is None
    stat.write_text("cpu  10 1 5 100 4 0 2 0 0 0\ncpu0 10 1 5 100 4 0 2 0 0 0\n")
    assert _cpu_jiffies(stat) == (18, 122)  # idle and iowait are not busy
