"""metrics.json's numbers on hand-made results whose answers are known, and its JSON."""

import csv
import json

import numpy as np
import pytest
from comanip.orchestrator.cosim.metrics import amplification_summary, error_growth, json_text, mode_metrics
from comanip.orchestrator.cosim.results import Result

H, T, T0 = 1e-4, 0.01, 0.005
N_T = 100  # rows per cycle


def cycles(fh, fr, extra=None):
    """A result of whole cycles with mean F_H = fh[k] and mean F_R = fr[k] on both axes (plus the final row)."""
    n = len(fh) * N_T
    t = np.arange(n + 1) * H
    FH = np.append(np.repeat(fh, N_T), fh[-1]).astype(float)
    FR = np.append(np.repeat(fr, N_T), fr[-1]).astype(float)
    cols = {"time": t, "Human.F_H_x": FH, "Human.F_H_y": -FH, "Controller.F_R_x": FR, "Controller.F_R_y": -FR}
    cols.update(extra or {})
    return Result(list(cols), np.column_stack(list(cols.values())), {"steps": n})


def test_the_ratio_of_means_is_ill_conditioned_the_median_is_not():
    # per-cycle ratios 3.1, 2.9, 3.0; a cycle with |F_H| <= 1 N is not counted
    r = cycles([10.0, -9.0, 5.0, 0.5], [31.0, -26.1, 15.0, 100.0])
    a = amplification_summary(r, T, T0)
    assert a["amplification_commanded_cycles"] == [3, 3]
    assert a["amplification_commanded"] == pytest.approx([3.0, 3.0])  # the median of 3.1, 2.9, 3.0
    assert a["amplification_commanded_mean_per_cycle"] == pytest.approx([3.0, 3.0])
    # 3.32: the forces nearly cancel
    assert a["amplification_commanded_ratio_of_means"] == pytest.approx([19.9 / 6.0] * 2)


def test_median_and_mean_differ_when_the_ratios_are_skewed():
    r = cycles([10.0, 10.0, 10.0], [30.0, 31.0, 35.0])
    a = amplification_summary(r, T, T0)
    assert a["amplification_commanded"][0] == pytest.approx(3.1)
    assert a["amplification_commanded_mean_per_cycle"][0] == pytest.approx(3.2)


def test_no_counted_cycle_gives_none_not_nan():
    a = amplification_summary(cycles([0.1, -0.2], [3.0, 3.0]), T, T0)
    assert a["amplification_commanded"] == [None, None] and a["amplification_commanded_cycles"] == [0, 0]


def _paper_like(n_cycles=3, F=50.0, F_max=100.0):
    fh = [F] * n_cycles
    n = n_cycles * N_T + 1
    x = np.linspace(0.0, 0.3, n)
    extra = {"Plant.x": x, "Plant.y": np.zeros(n), "Human.x_d": np.full(n, 0.3), "Human.y_d": np.zeros(n),
             "Controller.F_hat_x": np.full(n, 1.1 * F), "Controller.F_hat_y": np.full(n, -1.1 * F),
             "Plant.F_load_x": np.full(n, 2.5 * F), "Plant.F_load_y": np.full(n, -2.5 * F)}
    return cycles(fh, [3 * F] * n_cycles, extra)


def test_every_metric_on_a_known_result():
    m = mode_metrics(_paper_like(), T, T0, F_max=50.0)
    assert m["estimate_error_mean"] == pytest.approx(0.1) and m["estimate_error_max"] == pytest.approx(0.1)
    assert m["cycles_counted"] == 3 and m["amplification_commanded"] == pytest.approx([3.0, 3.0])
    assert m["amplification_felt"] == pytest.approx([2.5, 2.5])  # what the arm did, not what was commanded
    assert m["peak_F_H"] == [50.0, 50.0] and m["saturated_fraction"] == 1.0  # at F_max the whole time
    # the load reaches 1 cm from x_d = 0.3 m at x = 0.29 m: row 290 of 300 (x = 0.3 * k / 300)
    assert m["t_within_1cm_s"] == pytest.approx(291 * H) and m["final_error_m"] == 0.0
    assert "not_applicable" not in m


def test_metrics_that_need_missing_columns_say_so():
    r = cycles([5.0, 5.0], [15.0, 15.0])  # no plant, no estimate
    m = mode_metrics(r, T, T0, F_max=100.0)
    assert m["amplification_commanded"] == pytest.approx([3.0, 3.0]) and m["peak_F_H"] == [5.0, 5.0]
    assert set(m["not_applicable"]) == {"amplification_felt", "estimate_error", "t_within_1cm_s", "final_error_m"}
    assert "Plant.F_load_x" in m["not_applicable"]["amplification_felt"]
    assert "Controller.F_hat_x" in m["not_applicable"]["estimate_error"]
    assert "t_within_1cm_s" not in m and "estimate_error_mean" not in m


def test_cycle_metrics_need_every_step_and_one_cycle():
    m = mode_metrics(_paper_like(), T, T0, F_max=100.0, every_step=False)
    assert "--output-every 1" in m["not_applicable"]["amplification_commanded"] and "amplification_commanded" not in m
    assert m["peak_F_H"] == [50.0, 50.0]  # these need no cycle
    short = Result(["time", "Human.F_H_x", "Human.F_H_y", "Controller.F_R_x", "Controller.F_R_y"],
                   np.array([[0.0, 1, 1, 3, 3], [H, 1, 1, 3, 3]]), {})
    assert "shorter than one cycle" in mode_metrics(short, T, T0, 100.0)["not_applicable"]["amplification_commanded"]


def test_the_felt_force_of_a_step_is_paired_with_the_human_force_of_that_step():
    """The plant's F_load over [t_k, t_k+1] is its output after that step: the row of t_k+1 (metrics doc)."""
    fh = np.array([10.0, -20.0, 30.0])
    r = cycles(fh, 3 * fh)
    felt = 3.0 * np.concatenate([[0.0], r["Human.F_H_x"][:-1]])  # 3 F_H, one row later
    r = Result(r.names + ["Plant.F_load_x", "Plant.F_load_y"], np.column_stack([r.data, felt, -felt]), r.info)
    a = amplification_summary(r, T, T0, kind="felt")
    assert a["amplification_felt"] == pytest.approx([3.0, 3.0], abs=1e-12) and a["amplification_felt_cycles"] == [3, 3]


def test_the_estimate_error_growth_compares_the_last_half_second_with_the_one_before():
    t = np.arange(0.005, 2.0, 0.01)  # the ends: 1.995 s; the spans (1.495, 1.995] and (0.995, 1.495]
    e = np.where(t > 1.5, 2.0, np.where(t > 0.9, 1.0, 5.0))
    g = error_growth(t, e)
    assert g == {"estimate_error_last_N": 2.0, "estimate_error_before_N": 1.0, "estimate_error_growth": 2.0}
    assert error_growth(t[:50], e[:50])["estimate_error_growth"] is None  # shorter than two spans
    assert error_growth(t, None)["estimate_error_growth"] is None  # no estimate (the baseline)


def test_json_text_is_strict_json():
    text = json_text({"a": float("nan"), "b": [np.float64(1.5), np.int64(2), np.inf], "c": np.array([True]),
                      "d": -0.0})
    assert json.loads(text, parse_constant=lambda name: pytest.fail(f"bare {name}")) == {
        "a": None, "b": [1.5, 2, None], "c": [True], "d": 0.0}
    assert "NaN" not in text and "Infinity" not in text and "-0.0" not in text


def test_partial_results_drop_a_repeated_last_row(tmp_path):
    from fmpy.util import read_csv

    r = Result(["time", "A.x"], np.array([[0.0, 1.0], [0.1, 2.0], [0.1, 2.0]]), {})
    trimmed = r.without_repeated_last_row()
    assert trimmed.data.tolist() == [[0.0, 1.0], [0.1, 2.0]]
    assert trimmed.without_repeated_last_row() is trimmed
    path = trimmed.to_csv(tmp_path / "x.partial.csv")
    rows = read_csv(path)
    assert rows.dtype.names == ("time", "A.x") and rows["A.x"].tolist() == [1.0, 2.0]
    assert Result.from_csv(path).data.tolist() == trimmed.data.tolist()
    with open(path, newline="") as f:
        assert list(csv.reader(f)) == [["time", "A.x"], ["0.0", "1.0"], ["0.1", "2.0"]]
    plain = np.genfromtxt(path, delimiter=",", names=True)
    assert plain.dtype.names == ("time", "Ax") and plain["Ax"].tolist() == [1.0, 2.0]  # (numpy drops the dot)
