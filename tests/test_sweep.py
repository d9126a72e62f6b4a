"""comanip sweep without a cluster: the spec and its points, one point's row, the table and journal, the figures.

The Dask side (LocalCluster, --scheduler, resume after a kill, lost and recycled workers) is in
tests/test_sweep_dask.py.
"""

import csv
import json
import math
import os
from pathlib import Path

import pytest
from comanip.orchestrator.cli import main
from comanip.orchestrator.sweep.spec import SpecError, parse_spec
from comanip.orchestrator.sweep.table import Journal, flatten_row, read_journal, read_rows, write_table

from tests.optional import import_optional

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module", autouse=True)
def _prerequisites():
    import_optional("pyarrow", "pip install 'comanip[sweep]' (pyarrow)")
    import_optional("distributed", "pip install 'comanip[sweep]' (dask[distributed])")


ARM = ["Controller.l1", "Controller.l2", "Controller.m1", "Controller.m2", "Controller.J1", "Controller.J2"]


def spec_of(text, tmp_path, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return parse_spec(text, path)


# ------------------------------------------------------------------------------------------ spec and points


def test_grid_and_list_axes_span_their_product_first_axis_slowest(tmp_path):
    spec = spec_of("""
        [[axis]]
        name = "Plant.m_final"
        values = [5.0, 10.0]
        [[axis]]
        name = "Controller.Phi"
        grid = { start = 1.0, stop = 3.0, num = 3 }
    """, tmp_path)
    pts = spec.points()
    assert spec.count() == 6 == len(pts)
    assert [(p["Plant.m_final"], p["Controller.Phi"]) for p in pts] == [
        (5.0, 1.0), (5.0, 2.0), (5.0, 3.0), (10.0, 1.0), (10.0, 2.0), (10.0, 3.0)]


def test_log_grid(tmp_path):
    spec = spec_of('[[axis]]\nname = "Human.K"\ngrid = { start = 100.0, stop = 10000.0, num = 3, spacing = "log" }\n',
                   tmp_path)
    assert [p["Human.K"] for p in spec.points()] == pytest.approx([100.0, 1000.0, 10000.0])


def test_latin_hypercube_puts_one_sample_in_each_stratum_and_is_seeded(tmp_path):
    text = """
        [[axis]]
        name = "Human.K"
        range = [300.0, 700.0]
        [[axis]]
        name = "Controller.Phi"
        range = [1.0, 5.0]
        [[axis]]
        name = "mode"
        values = ["es", "baseline"]
        [sampling]
        method = "lhs"
        n = 10
        seed = 7
    """
    spec = spec_of(text, tmp_path)
    pts = spec.points()
    assert len(pts) == 20  # the grid axis (mode) times the 10 joint samples
    ks = sorted(p["Human.K"] for p in pts if p["mode"] == "es")
    assert [int((k - 300.0) / 40.0) for k in ks] == list(range(10))  # one sample per tenth of the range
    phis = sorted(p["Controller.Phi"] for p in pts if p["mode"] == "es")
    assert [int((v - 1.0) / 0.4) for v in phis] == list(range(10))
    assert spec_of(text, tmp_path, "again.toml").points() == pts  # same seed, same points
    assert spec_of(text.replace("seed = 7", "seed = 8"), tmp_path, "other.toml").points() != pts


def test_random_sampling_stays_in_range(tmp_path):
    spec = spec_of('[[axis]]\nname = "Human.K"\nrange = [300.0, 700.0]\n[sampling]\nmethod = "random"\nn = 50\n',
                   tmp_path)
    ks = [p["Human.K"] for p in spec.points()]
    assert len(ks) == 50 and all(300.0 <= k <= 700.0 for k in ks) and len(set(ks)) == 50


def test_a_derived_axis_scales_its_targets_from_their_base_values(tmp_path):
    spec = spec_of(f"""
        mode = "baseline"
        [[axis]]
        name = "model_error"
        values = [1.2]
        scale = {json.dumps(ARM)}
        [[axis]]
        name = "link"
        values = [0.5]
        set = ["Plant.l1", "Plant.l2"]
        [[axis]]
        name = "scheme"
        values = ["jacobi"]
    """, tmp_path)
    base = {"Controller.l1": 0.6, "Controller.l2": 0.6, "Controller.m1": 2.0, "Controller.m2": 2.0,
            "Controller.J1": 0.06, "Controller.J2": 0.06}
    settings, params = spec.assignments(spec.points()[0], base)
    assert settings == {"mode": "baseline", "scheme": "jacobi"}
    assert params["Controller.l1"] == pytest.approx(0.72) and params["Controller.J2"] == pytest.approx(0.072)
    assert params["Plant.l1"] == params["Plant.l2"] == 0.5


BAD_SPECS = [
    ("[[axis]]\nname = \"Plant.m_final\"\nvalues = [1.0]\nbogus = 1\n", "unknown key 'bogus'"),
    ("stop_time = -1\n[[axis]]\nname = \"Plant.m_final\"\nvalues = [1.0]\n", "stop_time = -1"),
    ("mode = \"fast\"\n[[axis]]\nname = \"Plant.m_final\"\nvalues = [1.0]\n", "mode = 'fast': allowed es, baseline"),
    ("x = 1\n", "unknown key 'x'"),
    ("scheme = \"jacobi\"\n", "no [[axis]]"),
    ("[[axis]]\nname = \"model_error\"\nvalues = [1.0]\n", "axis model_error: not a \"Component.parameter\""),
    ("[[axis]]\nname = \"Plant.m_final\"\nvalues = [1.0]\ngrid = {start = 1, stop = 2, num = 2}\n",
     "give exactly one of"),
    ("[[axis]]\nname = \"Plant.m_final\"\ngrid = {start = 1, stop = 2}\n", "grid: num is missing"),
    ("[[axis]]\nname = \"Plant.m_final\"\nrange = [1.0, 2.0]\n", "needs a [sampling] table"),
    ("[[axis]]\nname = \"Plant.m_final\"\nvalues = [\"a\"]\n", "'a' is not a number"),
    ("[[axis]]\nname = \"scheme\"\nvalues = [\"euler\"]\n", "allowed gauss-seidel, jacobi"),
    ("[fixed]\n\"Plant.m_final\" = 1.0\n[[axis]]\nname = \"Plant.m_final\"\nvalues = [1.0]\n", "[fixed] sets too"),
    ("[[axis]]\nname = \"Plant.m_final\"\nvalues = [1.0, 1.0]\n", "values repeat"),
    ("[[axis]]\nname = \"Plant.m_final\"\nvalues = [1.0\n", "not valid TOML"),
    ("[[axis]]\nname = \"mode\"\nvalues = [\"es\", \"es\"]\n", "axis mode: values repeat"),  # issue 24, item 11
    ("[[axis]]\nname = \"scheme\"\nvalues = [\"jacobi\", \"jacobi\"]\n", "axis scheme: values repeat"),
]


def test_a_spec_file_that_is_not_utf_8_or_not_a_file_is_one_line(tmp_path):
    from comanip.orchestrator.sweep.spec import load_spec

    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(b'# caf\xe9\n[[axis]]\nname = "mode"\nvalues = ["es"]\n')  # issue 24, item 7
    with pytest.raises(SpecError, match=r"latin1\.toml: not UTF-8 text .*byte 5 \(line 1\) is 0xe9"):
        load_spec(latin1)
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(SpecError, match="fifo.toml: a FIFO, not a regular file"):
        load_spec(fifo)  # not opened for reading: it would hang
    with pytest.raises(SpecError, match="a device, not a regular file"):
        load_spec("/dev/zero")


@pytest.mark.parametrize("text, expected", BAD_SPECS)
def test_a_malformed_spec_is_one_line_naming_the_file_and_the_key(tmp_path, text, expected):
    with pytest.raises(SpecError) as info:
        spec_of(text, tmp_path, "bad.toml")
    message = str(info.value)
    assert expected in message and "bad.toml" in message and "\n" not in message, message


def test_spec_names_are_checked_against_the_systems_fmus_before_any_worker_starts(tmp_path, fmus, capsys):
    cases = [
        ('[[axis]]\nname = "Plant.mass"\nvalues = [1.0]\n', "the system has no parameter Plant.mass (parameters of "
                                                            "Plant: "),
        ('[[axis]]\nname = "Plant.m_final"\nvalues = [5.0, -1.0]\n', "axis point 1: Plant.m_final = -1 is out of "
                                                                  "range: allowed >= 0"),
        # the same checks as comanip run --set (scenario.values.check_value): a type, an Integer
        ('[fixed]\n"Plant.l1" = "abc"\n[[axis]]\nname = "Plant.m_final"\nvalues = [5.0]\n',
         "[fixed]: Plant.l1 is a Real, not a String ('abc')"),
        ('[fixed]\n"Plant.substeps" = 2.5\n[[axis]]\nname = "Plant.m_final"\nvalues = [5.0]\n',
         "[fixed]: Plant.substeps = 2.5: must be an integer"),
        ('[[axis]]\nname = "Controller.delay_steps"\nvalues = [0, 0.5]\n', "Controller.delay_steps is an Integer"),
        ('[fixed]\n"Robot.x" = 1\n[[axis]]\nname = "Plant.m_final"\nvalues = [5.0]\n', "components: Controller, "
                                                                                     "Human, Plant"),
        # issue 24, item 11: no run-time inf, no rounded Integer, no 1e300 s of steps
        ('[[axis]]\nname = "heavy"\nscale = ["Plant.m_final"]\nvalues = [1.0, 1e308]\n',
         "axis point 1 (heavy = 1e+308 x the base 10.0 of Plant.m_final): Plant.m_final = inf: must be a finite"),
        ('[[axis]]\nname = "sub"\nscale = ["Plant.substeps"]\nvalues = [1.0, 1.5]\n',
         "axis point 1 (sub = 1.5 x the base 1 of Plant.substeps): Plant.substeps = 1.5: must be an integer"),
        ('stop_time = 1e300\n[[axis]]\nname = "Plant.m_final"\nvalues = [5.0]\n', "stop_time 1e+300: 1e+304 steps"),
        ('stop_time = 1e5\n[[axis]]\nname = "Plant.m_final"\nvalues = [5.0]\n', "stop_time = 100000: the result "
                                                                                "table would need"),
    ]
    for i, (text, expected) in enumerate(cases):
        path = tmp_path / f"bad{i}.toml"
        path.write_text(text)
        assert main(["sweep", str(path), "--out", str(tmp_path / f"t{i}.parquet")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err and "Traceback" not in err, err
        assert not list(tmp_path.glob(f"t{i}*"))  # nothing written


def test_command_line_errors_exit_2_in_one_line(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[[axis]]\nname = "Plant.m_final"\nvalues = [5.0]\n')
    for argv, expected in [
        (["sweep", str(tmp_path / "none.toml")], "no such file"),
        (["sweep", str(spec), "--workers", "0"], "--workers 0: must be an integer >= 1"),
        (["sweep", str(spec), "--out", str(tmp_path / "t.csv")], "the table is a .parquet file"),
        (["sweep", str(spec), "--resume", "--overwrite"], "give one"),
        (["sweep", str(spec), "--scheduler", "127.0.0.1:8786"], "expected tcp://HOST:PORT"),
        (["sweep", "plot"], "the table (.parquet, or a journal .partial.jsonl) is missing"),
        (["sweep", "plot", str(tmp_path / "none.parquet")], "no such file"),
    ]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err, (argv, err)


def test_the_sweep_request_names_the_keyword_arguments(tmp_path):
    from comanip.orchestrator.errors import UserError
    from comanip.orchestrator.sweep.request import sweep_options
    from comanip.orchestrator.sweep.runner import DEFAULT_RECYCLE_AFTER

    spec = tmp_path / "s.toml"
    spec.write_text('[[axis]]\nname = "Plant.m_final"\nvalues = [5.0]\n')
    for kwargs, start in [({"resume": True, "overwrite": True}, "resume and overwrite: give one"),
                          ({"workers": 0}, "workers 0: must be an integer >= 1"),
                          ({"workers": 1, "scheduler": "tcp://127.0.0.1:1"}, "workers is for the local cluster; "
                                                                            "with scheduler"),
                          ({"out": tmp_path / "t.csv"}, f"out {tmp_path / 't.csv'}: the table is a .parquet file "
                                                        "(csv adds")]:
        with pytest.raises(UserError) as caught:
            sweep_options(spec, **kwargs)
        assert str(caught.value).startswith(start) and "--" not in str(caught.value), kwargs
    options = sweep_options(spec)
    assert options.table == Path("results") / "s.parquet" and options.recycle_after == DEFAULT_RECYCLE_AFTER


def test_the_worked_example_spec_reads_and_spans_49_points():
    from comanip.orchestrator.sweep.spec import EXAMPLE_SPEC, load_spec

    spec = load_spec(EXAMPLE_SPEC)
    assert spec.count() == 49 and [a.name for a in spec.axes] == ["Plant.m_final", "model_error"]
    assert spec.axes[1].scale == tuple(ARM)
    assert (ROOT / "docs" / "sweep-model-error.toml").read_bytes() == EXAMPLE_SPEC.read_bytes()  # the docs' path


def test_sweep_example_prints_the_worked_spec_or_writes_it_once(tmp_path, capsys):
    from comanip.orchestrator.sweep.spec import EXAMPLE_SPEC, load_spec

    assert main(["sweep", "--example"]) == 0
    printed = capsys.readouterr().out
    assert printed == EXAMPLE_SPEC.read_text(encoding="utf-8")
    target = tmp_path / "mine.toml"
    assert main(["sweep", "--example", "--out", str(target)]) == 0
    assert capsys.readouterr().out == f"spec: {target} (comanip sweep {target} runs it)\n"
    assert target.read_text(encoding="utf-8") == printed and load_spec(target).count() == 49
    target.write_text("# mine now\n")
    for argv, expected in [(["sweep", "--example", "--out", str(target)], "comanip does not replace it"),
                           (["sweep", "--example", str(target)], "--example takes no SPEC"),
                           (["sweep"], "the spec (TOML) is missing; comanip sweep --example prints a worked one")]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err, (argv, err)
    assert target.read_text() == "# mine now\n"  # never replaced


# --------------------------------------------------------------------------------------------- one point


def _task(params, point=0, stop_time=0.2, scheme="gauss-seidel"):
    from comanip.plant.parameters import PLANT_PARAMETERS

    full = {f"Plant.{k}": v[0] for k, v in PLANT_PARAMETERS.items()}
    full.update(params)
    return {"point": point, "params": full, "scheme": scheme, "stop_time": stop_time, "step": 1e-4,
            "in_process": True, "digest": None, "floquet": True}


def test_a_point_row_carries_every_metric_the_metrics_module_gives():
    from comanip.orchestrator.cosim.closed_loop import simulate_closed_loop
    from comanip.orchestrator.cosim.metrics import mode_metrics
    from comanip.orchestrator.sweep.worker import run_point

    row = run_point(_task({}))
    assert row["status"] == "ok" and row["message"] == "" and row["t_end_s"] == pytest.approx(0.2)
    expected = mode_metrics(simulate_closed_loop(stop_time=0.2), 0.01, 0.005, 100.0)
    assert set(row["metrics"]) == set(expected)  # whatever keys metrics has today
    assert row["metrics"]["amplification_commanded"] == pytest.approx(expected["amplification_commanded"])
    flat = flatten_row({**row, "attempts": 1}, {"Plant.m_final": 10.0})
    for key, value in expected.items():
        if isinstance(value, list):
            assert f"{key}_x" in flat and f"{key}_y" in flat
        elif key not in ("wall_time_s", "real_time_factor"):
            assert flat[key] == value, key
    assert row["wall_s"] > 0 and row["worker"] == "local" and row["worker_pid"] > 0


def test_a_diverging_point_is_recorded_as_diverged_with_the_time_it_diverged():
    from comanip.orchestrator.sweep.worker import run_point

    row = run_point(_task({"Plant.m_delta": 0.0, "Plant.m_final": 10.0, "Controller.delay_steps": 0},
                          scheme="jacobi"))
    assert row["status"] == "diverged" and "(estimator diverged)" in row["message"]
    assert 0.0 < row["t_end_s"] < 0.1 and row["metrics"] is None


def test_a_bad_parameter_is_a_failed_point_not_a_diverged_one():
    from comanip.orchestrator.sweep.worker import run_point

    row = run_point(_task({"Controller.T0": 0.02}))
    assert row["status"] == "failed" and "T0 = 0.02" in row["message"]


# ------------------------------------------------------------------------------------ table and journal


def test_flatten_spreads_per_axis_pairs_and_drops_non_finite_values():
    row = {"point": 3, "status": "ok", "message": "", "attempts": 1, "wall_s": 1.5, "worker": "w", "worker_pid": 9,
           "metrics": {"amplification_commanded": [2.9, 3.1], "peak_F_H": [1.0, float("nan")], "cycles_counted": 7,
                       "t_within_1cm_s": None, "nested": {"a": 1.0}, "point": 99}}
    flat = flatten_row(row, {"Plant.m_final": 10.0})
    assert flat["amplification_commanded_x"] == 2.9 and flat["amplification_commanded_y"] == 3.1
    assert flat["peak_F_H_y"] is None and flat["t_within_1cm_s"] is None and flat["nested.a"] == 1.0
    assert flat["point"] == 3 and flat["metric.point"] == 99  # a metric never overwrites the bookkeeping


def test_a_journal_cut_short_by_a_crash_keeps_its_whole_rows(tmp_path):
    path = tmp_path / "t.partial.jsonl"
    j = Journal(path, {"fingerprint": "f", "axes": ["x"], "inputs": ["x"]})
    j.append({"point": 0, "status": "ok", "x": float("inf")})
    j.append({"point": 1, "status": "ok"})
    j.close()
    with open(path, "a") as f:
        f.write('{"point": 2, "sta')  # the line being written when the process died
    header, rows = read_journal(path)
    assert header["fingerprint"] == "f" and [r["point"] for r in rows] == [0, 1] and rows[0]["x"] is None


HEADER = '{"comanip_sweep": 1, "fingerprint": "f", "axes": ["Plant.m_final"], "inputs": ["Plant.m_final"]}\n'
DAMAGED_JOURNALS = [  # issue 24, item 8: each was a traceback from --resume and from sweep plot
    ("not-utf-8", HEADER.encode() + b"\xff\xfe bad\n" + b'{"point": 0, "status": "ok"}\n', "line 2 is not JSON text"),
    ("a-list", b"[1, 2, 3]\n", "line 1: not a comanip sweep journal"),
    ("no-point", (HEADER + '{"status": "ok"}\n{"point": 1, "status": "ok"}\n').encode(), "line 2: not a row"),
    ("a-number", (HEADER + '7\n{"point": 1, "status": "ok"}\n').encode(), "line 2: not a row"),
    ("point-true", (HEADER + '{"point": true, "status": "ok"}\n{"point": 1, "status": "ok"}\n').encode(),
     "line 2: not a row"),
    ("header-without-axes", b'{"comanip_sweep": 1}\n{"point": 0, "status": "ok"}\n', "no list of axes"),
]


@pytest.mark.parametrize("data, expected", [c[1:] for c in DAMAGED_JOURNALS], ids=[c[0] for c in DAMAGED_JOURNALS])
def test_a_damaged_journal_is_one_line_from_resume_and_from_plot(tmp_path, fmus, capsys, data, expected):
    spec = tmp_path / "s.toml"
    spec.write_text('stop_time = 0.01\n[[axis]]\nname = "Plant.m_final"\nvalues = [5.0, 10.0]\n')
    journal = tmp_path / "t.partial.jsonl"
    journal.write_bytes(data)
    for argv in (["sweep", "plot", str(journal)], ["sweep", str(spec), "--out", str(tmp_path / "t.parquet"),
                                                   "--resume"]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "t.partial.jsonl" in err and expected in err and "Traceback" not in err, err
    assert journal.read_bytes() == data and sorted(p.name for p in tmp_path.iterdir()) == ["s.toml",
                                                                                          "t.partial.jsonl"]


def test_the_table_is_parquet_with_the_spec_in_its_metadata_and_a_csv_common_tools_read(tmp_path):
    import pyarrow.parquet as pq

    rows = [{"point": 1, "Plant.m_final": 20.0, "status": "diverged", "amplification_commanded_x": None,
             "worker_pid": 5},
            {"point": 0, "Plant.m_final": 10, "status": "ok", "amplification_commanded_x": 3.0, "worker_pid": 4}]
    out = write_table(tmp_path / "t.parquet", rows, {"fingerprint": "f", "axes": ["Plant.m_final"]},
                      first=["point", "Plant.m_final"], csv=tmp_path / "t.csv")
    table = pq.read_table(out)
    assert table.column_names[:2] == ["point", "Plant.m_final"]
    assert table.column("point").to_pylist() == [0, 1]
    assert table.column("Plant.m_final").to_pylist() == [10.0, 20.0]  # one type per column
    assert json.loads(table.schema.metadata[b"comanip.sweep"])["fingerprint"] == "f"
    with open(tmp_path / "t.csv") as f:
        got = list(csv.DictReader(f))
    assert [r["status"] for r in got] == ["ok", "diverged"] and float(got[0]["amplification_commanded_x"]) == 3.0
    meta, back, complete = read_rows(out)
    assert complete and meta["axes"] == ["Plant.m_final"] and back[1]["status"] == "diverged"
    assert not list(tmp_path.glob("*.tmp-*"))


# ---------------------------------------------------------------------------------------------- figures


def _grid_rows():
    rows, k = [], 0
    for m in (2.0, 4.0, 6.0, 10.0):
        for e in (0.8, 1.0, 1.2):
            diverged = m * 1.0 < 5.0 * e
            cls = "diverged" if diverged else "growing" if m < 5.0 * e + 1 else "saturated" if m == 10.0 and e == 0.8 \
                else "stable"
            rows.append({"point": k, "Plant.m_final": m, "model_error": e, "status": "diverged" if diverged else "ok",
                         "class": cls, "amplification_commanded_x": None if diverged else 3.0 / e ** 1.5,
                         "amplification_commanded_y": None if diverged else 3.0 / e,
                         "amplification_felt_x": None if diverged else 3.0,
                         "amplification_felt_y": None if diverged else 2.9,
                         "peak_F_H_x": None if diverged else 50 + m, "peak_F_H_y": None if diverged else 51 + m})
            k += 1
    return rows


def _png_size(path):
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_plot_draws_a_heat_map_with_the_stability_boundary(tmp_path, capsys):
    table = write_table(tmp_path / "grid.parquet", _grid_rows(), {"axes": ["Plant.m_final", "model_error"],
                                                                  "points": 12, "settings": {}})
    assert main(["sweep", "plot", str(table)]) == 0
    assert capsys.readouterr().out.strip() == f"figure: {tmp_path / 'grid.png'}"
    w, h = _png_size(tmp_path / "grid.png")
    assert w > 600 and h > 500


def test_plot_draws_curves_with_bands_for_one_axis_and_scatter_for_samples(tmp_path):
    from comanip.orchestrator.sweep.plot import plot_table

    table = write_table(tmp_path / "g.parquet", _grid_rows(), {"axes": ["Plant.m_final", "model_error"],
                                                               "points": 12})
    out = plot_table(table, metrics=["amplification_commanded"], x="Plant.m_final", y=None, out=tmp_path / "curve.png")
    assert _png_size(out)[0] > 600
    # one axis only: a curve (the other inputs give the band)
    one = write_table(tmp_path / "one.parquet", _grid_rows(), {"axes": ["Plant.m_final"], "points": 12})
    assert _png_size(plot_table(one, metrics=["peak_F_H_x"]))[0] > 300
    sampled = [{"point": i, "Human.K": 300 + 37.0 * i, "Controller.Phi": 1 + (i * 7 % 10) / 3, "status": "ok",
                "peak_F_H_x": 40.0 + i} for i in range(10)]
    s = write_table(tmp_path / "s.parquet", sampled, {"axes": ["Human.K", "Controller.Phi"], "points": 10})
    assert _png_size(plot_table(s, metrics=["peak_F_H_x"]))[0] > 300


def test_plot_titles_axes_and_classes_say_what_was_run():
    from comanip.orchestrator.sweep.plot import _axis_label, _title, _worst

    meta = {"axes": ["Plant.m_final", "scheme"], "points": 4, "spec_path": "s.toml",
            "settings": {"mode": "es", "scheme": "gauss-seidel", "stop_time": 10.0}}
    title = _title(meta, "t.parquet", 4, True)
    assert "mode es" in title and "gauss-seidel" not in title  # the scheme is an axis: no single scheme to name
    assert _axis_label("Plant.m_final", {"Plant.m_final": "kg"}) == "Plant.m_final [kg]"
    assert _axis_label("scheme", {}) == "scheme"
    assert _worst({"stable", "saturated", "growing"}) == "growing" and _worst({"failed", "diverged"}) == "failed"


def test_plot_names_what_the_table_has_when_asked_for_what_it_lacks(tmp_path, capsys):
    table = write_table(tmp_path / "g.parquet", _grid_rows(), {"axes": ["Plant.m_final", "model_error"]})
    assert main(["sweep", "plot", str(table), "--metric", "speed"]) == 2
    err = capsys.readouterr().err
    assert "no metric 'speed' (numeric columns: amplification_commanded_x, amplification_commanded_y" in err
    assert err.count("\n") == 1
    assert main(["sweep", "plot", str(table), "--x", "Human.K"]) == 2
    assert "not an axis of" in capsys.readouterr().err


# ---------------------------------------------------- the worked example's numbers (docs/results.md)


@pytest.mark.parametrize("m_final, error, expected", [
    # (felt, commanded) per-cycle medians, x and y; or where it diverged [s]
    (10.0, 1.0, ((2.999, 2.996), (2.999, 2.996))),
    (10.0, 1.2, ((3.103, 3.230), (2.501, 2.497))),
    (10.0, 0.8, ((2.935, 2.851), (3.750, 3.747))),
    (15.0, 1.3, ((3.145, 3.353), (2.307, 2.304))),
    (2.0, 0.7, ((2.897, 2.760), (4.294, 4.285))),  # growing: the horizon is too short to see it diverge
    (8.0, 1.2, 6.53),  # diverges [at t s] once the load has lost most of its 40 kg
    (4.0, 1.0, 7.38),
])
def test_the_worked_examples_numbers(m_final, error, expected):
    """docs/results.md, "Robustness studies": the paper's load with another final mass and a common model error."""
    from comanip.orchestrator.sweep.worker import run_point

    params = {"Plant.m_final": m_final, **{k: v * error for k, v in
                                            zip(ARM, (0.6, 0.6, 2.0, 2.0, 0.06, 0.06))}}
    row = run_point(_task(params, stop_time=10.0))
    if not isinstance(expected, tuple):
        assert row["status"] == row["class"] == "diverged", row["message"]
        assert row["t_end_s"] == pytest.approx(expected, abs=0.005), row["message"]
        assert row["floquet_radius"] > 1
    else:
        assert row["status"] == "ok", row["message"]
        felt, commanded = expected
        assert row["metrics"]["amplification_felt"] == pytest.approx(felt, abs=0.0005)
        assert row["metrics"]["amplification_commanded"] == pytest.approx(commanded, abs=0.0005)
        # (10 kg, s = 1.2) runs quiet for 10 s, but its radius at 10 kg is 1.12 (issue 33): unstable-predicted
        assert row["class"] == ("growing" if (m_final, error) == (2.0, 0.7) else
                                "unstable-predicted" if row["floquet_radius"] > 1 else "stable")
        assert (row["floquet_radius"] > 1) == ((m_final, error) in ((2.0, 0.7), (10.0, 1.2)))
        assert math.isfinite(row["metrics"]["peak_F_H"][0])
