"""`comanip run` end to end, as a user calls it (subprocesses)."""

import hashlib
import json
import os
import pty
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from comanip.controller.parameters import CONTROLLER_PARAMETERS
from comanip.orchestrator.cosim.results import Result
from comanip.orchestrator.fmu_build import FMU_SPECS
from comanip.plant.parameters import HUMAN_PARAMETERS, PLANT_PARAMETERS
from fmpy.util import read_csv

COMANIP = [sys.executable, "-m", "comanip"]
REPO = Path(__file__).resolve().parents[1]


def comanip(*args, timeout=300, **kwargs):
    return subprocess.run([*COMANIP, *args], capture_output=True, text=True, timeout=timeout, **kwargs)


FIGURE_NAMES = ("fig6_estimation.png", "fig7_displacement.png", "fig8_human_force.png", "mass_and_amplification.png")


def caption_of(png):
    """A figure's caption: the Description text of the PNG ``comanip run`` wrote."""
    from PIL import Image

    with Image.open(png) as image:
        return image.text["Description"]


def strict_json(path):
    """metrics.json parsed as strict JSON: a bare NaN or Infinity fails."""
    def refuse(name):
        raise AssertionError(f"{path}: {name} is not JSON")

    return json.loads(Path(path).read_text(), parse_constant=refuse)


class OnATerminal:
    """`comanip` with its stderr on a pseudo-terminal (as a user sees it: progress bar, status lines)."""

    def __init__(self, *args, env=None):
        master, slave = pty.openpty()
        self.master, self.text = master, ""
        self.proc = subprocess.Popen([*COMANIP, *args], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=slave, env=env, text=True)
        os.close(slave)

    def _read(self, timeout):
        ready, _, _ = select.select([self.master], [], [], timeout)
        if not ready:
            return False
        try:
            chunk = os.read(self.master, 4096)
        except OSError:  # the other end closed
            return None
        if not chunk:
            return None
        self.text += chunk.decode(errors="replace")
        return True

    def wait_for(self, pattern, timeout=120):
        """Read stderr until ``pattern`` shows (an observable event); fails after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while not re.search(pattern, self.text):
            left = deadline - time.monotonic()
            assert left > 0 and self._read(left) is not None, f"no {pattern!r} on stderr: {self.text!r}"
        return self.text

    def finish(self, timeout=120):
        """Wait for the process; returns (status, stdout, everything written on stderr)."""
        try:
            out, _ = self.proc.communicate(timeout=timeout)
            while self._read(0.2):
                pass
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            os.close(self.master)
        return self.proc.returncode, out, self.text


# --------------------------------------------------------------------------------------- manners


def test_help_lists_commands_and_version():
    out = comanip("--help")
    assert out.returncode == 0
    for cmd in ("build", "run", "info", "ssp", "design", "target"):
        assert re.search(rf"^\s+{cmd}\s+\S", out.stdout, re.M), cmd  # each with a line of help
    version = comanip("--version")
    assert version.returncode == 0 and re.fullmatch(r"comanip \S+( \(git [0-9a-f]{12}(, modified)?\))?\n",
                                                    version.stdout), version.stdout


def test_help_is_plain_text_with_defaults_and_every_subcommand():
    run = " ".join(comanip("run", "--help").stdout.split())
    assert "``" not in run and ":func:" not in run
    assert "default: the system's, else gauss-seidel" in run and "default: results/" in run
    for fmpy_name in ("--step-size", "--start-values", "--output-file", "--output-interval", "--output-every"):
        assert fmpy_name in run
    ssp = comanip("ssp", "--help").stdout
    for sub in ("pack", "validate", "unpack", "repack"):
        assert re.search(rf"^\s+{sub}\s+\S", ssp, re.M), sub
    unpack = comanip("ssp", "unpack", "--help").stdout
    assert "FILE        the .ssp archive" in unpack and "FOLDER" in unpack


# --------------------------------------------------------------------------------------- results


def test_short_run_writes_every_file_and_its_provenance(fmus, tmp_path):
    out = comanip("run", "--stop-time", "0.2", "--out", str(tmp_path), "--set", "Controller.Phi=2.5")
    assert out.returncode == 0, out.stderr
    for name in ("es.csv", "baseline.csv", "fig6_estimation.png", "fig7_displacement.png",
                 "fig8_human_force.png", "mass_and_amplification.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    es = Result.from_csv(tmp_path / "es.csv")
    assert es.names[0] == "time" and "Plant.x" in es.names and "Controller.F_hat_x" in es.names
    assert len(es) == 2001 and es.time[-1] == pytest.approx(0.2)
    fm = read_csv(tmp_path / "es.csv")  # fmpy's reader
    assert fm.dtype.names == tuple(es.names) and np.array_equal(fm["Plant.x"], es["Plant.x"])
    metrics = strict_json(tmp_path / "metrics.json")
    keys = {"status", "file", "amplification_commanded", "amplification_commanded_mean_per_cycle",
            "amplification_commanded_ratio_of_means", "amplification_felt", "amplification_felt_mean_per_cycle",
            "amplification_felt_ratio_of_means", "estimate_error_growth", "estimate_error_mean", "estimate_error_max",
            "peak_F_H", "saturated_fraction", "t_within_1cm_s", "final_error_m", "steps", "wall_time_s",
            "real_time_factor"}
    assert keys <= set(metrics["es"]) and keys <= set(metrics["baseline"])
    assert metrics["es"]["steps"] == 2000 and metrics["es"]["status"] == "complete"
    assert metrics["baseline"]["amplification_commanded"] == [0.0, 0.0]
    assert metrics["es"]["amplification_commanded"] == pytest.approx([2.5, 2.5], abs=0.05)
    assert metrics["es"]["amplification_felt"] == pytest.approx([2.5, 2.5], abs=0.05)  # an exact model: the same
    p = metrics["provenance"]
    assert p["status"] == "complete" and re.fullmatch(r"[0-9a-f]{32}", p["run_id"])
    assert p["started"] <= p["ended"] and p["command"][:2] == ["comanip", "run"]
    assert "Controller.Phi=2.5" in p["command"]
    assert p["system"]["file"].endswith("ssp/comanip.ssd") and p["system"]["parameter_sets"][0]["file"].endswith(
        "paper.ssv") and len(p["system"]["parameter_sets"][0]["sha256"]) == 64
    assert p["experiment"] == {"start_time_s": 0.0, "stop_time_s": 0.2, "step_size_s": 1e-4, "steps": 2000,
                               "scheme": "gauss-seidel", "output_every_steps": 1, "output_interval_s": 1e-4,
                               "real_time": False}
    assert p["host"]["cpu_count"] == os.cpu_count() and p["comanip"]["version"]
    if (REPO / ".git").exists():
        assert re.fullmatch(r"[0-9a-f]{40}", p["comanip"]["git"]["commit"])
    assert {f["name"] for f in p["files"]} == {"es.csv", "baseline.csv", "fig6_estimation.png",
                                               "fig7_displacement.png", "fig8_human_force.png",
                                               "mass_and_amplification.png"}
    for f in p["files"]:  # what a later run needs to prove the file is comanip's (docs/commands.md, "comanip run")
        data = (tmp_path / f["name"]).read_bytes()
        assert f["size"] == len(data) and f["sha256"] == hashlib.sha256(data).hexdigest()
    es_params = p["parameters"]["es"]
    assert es_params["Controller.Phi"] == {"value": 2.5, "source": "--set Controller.Phi=2.5"}
    assert es_params["Controller.mode"]["value"] == 1 and p["parameters"]["baseline"]["Controller.mode"]["value"] == 0
    assert es_params["Controller.delay_steps"]["value"] == 0  # the master's: Gauss-Seidel, controller before plant
    assert es_params["Plant.m_final"]["source"].endswith("paper.ssv")
    assert len(es_params) == len(PLANT_PARAMETERS) + len(HUMAN_PARAMETERS) + len(CONTROLLER_PARAMETERS)  # all
    for name in FIGURE_NAMES:  # every caption names the change; the master's host delay goes with the scheme
        caption = caption_of(tmp_path / name)
        assert caption.endswith("Run: gauss-seidel scheme (the master's host delay Controller.delay_steps = 0); "
                                "modes es, baseline; h = 0.0001 s, 0.2 s; parameters off the FMUs' defaults: "
                                "Controller.Phi = 2.5."), (name, caption)


def test_step_moves_the_controllers_h_with_it(fmus, tmp_path):
    out = comanip("run", "--mode", "es", "--stop-time", "0.3", "--step-size", "2e-4", "--no-plots",
                  "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    m = strict_json(tmp_path / "metrics.json")
    h = m["provenance"]["parameters"]["es"]["Controller.h"]
    assert h["value"] == 2e-4 and h["source"].startswith("--step")
    es = Result.from_csv(tmp_path / "es.csv")
    assert np.allclose(np.diff(es.time), 2e-4) and len(es) == 1501
    # the estimator works at h = 0.2 ms
    assert m["es"]["amplification_commanded"] == pytest.approx([3.0, 3.0], abs=0.05)


def test_a_pinned_h_is_checked_against_the_step_before_the_run(fmus, tmp_path):
    bad = comanip("run", "--mode", "es", "--stop-time", "0.03", "--step", "3e-4", "--set", "Controller.h=2e-4",
                  "--out", str(tmp_path / "bad"))
    assert bad.returncode == 2 and "does not divide --step 0.0003" in bad.stderr
    assert not (tmp_path / "bad").exists()  # nothing instantiated, nothing written
    ok = comanip("run", "--mode", "es", "--stop-time", "0.01", "--step", "2e-4", "--set", "Controller.h=1e-4",
                 "--no-plots", "--out", str(tmp_path / "ok"))
    assert ok.returncode == 0, ok.stderr
    assert "note: Controller.h = 0.0001 s (--set Controller.h=1e-4) with a macro step of 0.0002 s: the controller " \
           "takes 2 of its steps per macro step" in ok.stdout


def test_mode_and_a_set_controller_mode(fmus, tmp_path):
    clash = comanip("run", "--mode", "es", "--stop-time", "0.01", "--set", "Controller.mode=0", "--out", str(tmp_path))
    assert clash.returncode == 2 and "--set Controller.mode=0 asks for the baseline mode, --mode es" in clash.stderr
    alone = comanip("run", "--stop-time", "0.01", "--no-plots", "--set", "Controller.mode=0", "--out", str(tmp_path))
    assert alone.returncode == 0, alone.stderr
    assert "note: --set Controller.mode=0: running the baseline mode only" in alone.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["baseline.csv", "metrics.json"]


def test_fmpy_names_for_a_single_mode(fmus, tmp_path):
    target = tmp_path / "sub" / "mine.csv"
    out = comanip("run", "--mode", "es", "--stop-time", "0.05", "--output-file", str(target), "--output-interval",
                  "1ms", "--start-values", "Controller.Phi", "2", "Human.K", "400", "--no-plots")
    assert out.returncode == 0, out.stderr
    rows = read_csv(target)
    assert np.allclose(np.diff(rows["time"]), 1e-3) and rows["time"][-1] == pytest.approx(0.05)
    m = strict_json(tmp_path / "sub" / "metrics.json")
    assert m["es"]["file"] == "mine.csv" and m["provenance"]["experiment"]["output_every_steps"] == 10
    applied = m["provenance"]["parameters"]["es"]
    assert applied["Controller.Phi"]["value"] == 2 and applied["Human.K"]["source"] == "--start-values Human.K 400"


def test_decimated_output_says_what_it_skips(fmus, tmp_path):
    out = comanip("run", "--mode", "es", "--stop-time", "0.1", "--output-every", "10", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "metrics not applicable: amplification_commanded, amplification_felt, estimate_error" in out.stdout
    assert "figure skipped: fig6_estimation.png: needs a row at every macro step" in out.stdout
    assert "figure skipped: mass_and_amplification.png" in out.stdout
    assert (tmp_path / "fig7_displacement.png").exists() and (tmp_path / "fig8_human_force.png").exists()
    m = strict_json(tmp_path / "metrics.json")
    assert "amplification_commanded" not in m["es"]
    assert "--output-every 1" in m["es"]["not_applicable"]["amplification_commanded"]
    assert m["es"]["peak_F_H"][0] > 10.0  # the metrics that do not need every step are there
    assert set(m["provenance"]["figures_skipped"]) == {"fig6_estimation.png", "mass_and_amplification.png"}


@pytest.mark.parametrize("assignment, words", [
    ("Robot.l1=0.5", "no component 'Robot'"),
    ("Controller.gain=1", "component Controller has no parameter 'gain'"),
    ("Controller.T0=fast", "'fast' is not a number"),
    ("Controller.T0", "expected Component.parameter=value"),
    ("Controller.T0=0.02", "parameter T0 = 0.02 is out of range: allowed 0 < T0 < T"),  # refused by the FMU
    ("Plant.l1=-1", "Plant.l1 = -1 is out of range: allowed >= 0 (min/max of "),  # its declared range
    ("Plant.substeps=1e9", "Plant.substeps = 1000000000 is out of range: allowed an integer in [1, 1000]"),
])
def test_bad_set_is_one_line_error(fmus, tmp_path, assignment, words):
    out = comanip("run", "--stop-time", "0.01", "--mode", "es", "--out", str(tmp_path), "--set", assignment)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and f"--set {assignment}" in lines[0], out.stderr
    assert "Traceback" not in out.stderr
    assert not list(tmp_path.iterdir())


def test_ssv_parameter_set_applies(fmus, tmp_path):
    from comanip.orchestrator.system.ssv import write_ssv

    ssv = write_ssv(tmp_path / "phi1.ssv", {"Controller.Phi": 1.0})
    out = comanip("run", "--stop-time", "0.3", "--mode", "es", "--no-plots", "--ssv", str(ssv), "--out",
                  str(tmp_path / "out"))
    assert out.returncode == 0, out.stderr
    metrics = strict_json(tmp_path / "out" / "metrics.json")
    assert metrics["es"]["amplification_commanded"][0] == pytest.approx(1.0, abs=0.05)
    assert metrics["provenance"]["ssv"][0]["file"] == str(ssv)
    assert metrics["provenance"]["parameters"]["es"]["Controller.Phi"]["source"] == f"--ssv {ssv}"


def test_failing_fmu_leaves_a_plain_partial_file(fmus, tmp_path):
    out = comanip("run", "--stop-time", "0.05", "--mode", "es", "--out", str(tmp_path),
                  "--set", "Plant.q2_0=0.5235987755982988")
    assert out.returncode == 1
    assert "singular" in out.stderr and "Traceback" not in out.stderr and len(out.stderr.splitlines()) == 1
    partial = tmp_path / "es.partial.csv"
    assert partial.read_text().startswith('"time",')  # plain: no comment line
    rows = read_csv(partial)  # fmpy reads it
    assert len(rows) >= 1 and np.all(np.diff(rows["time"]) > 0)  # the last row is not written twice
    assert not (tmp_path / "es.csv").exists()
    m = strict_json(tmp_path / "metrics.json")
    assert m["provenance"]["status"] == "failed" and m["es"]["status"] == "partial"
    assert m["es"]["file"] == "es.partial.csv" and "singular" in m["es"]["error"]


def test_interrupted_run_is_marked_partial(fmus, tmp_path):
    run = OnATerminal("run", "--stop-time", "20", "--mode", "es", "--no-plots", "--out", str(tmp_path))
    run.wait_for(r"es\s+\[#*\s*\]\s+\d+\.\d%")  # the progress bar: the co-simulation is stepping
    run.proc.send_signal(signal.SIGINT)
    status, _, err = run.finish()
    assert status == 130, err
    assert re.search(r"comanip run: es: interrupted at t = [\d.]+ s \(step \d+ of 200000\); simulated so far: ", err)
    partial = tmp_path / "es.partial.csv"
    part = Result.from_csv(partial)
    assert 0.0 < part.time[-1] < 20.0 and np.all(np.diff(part.time) > 0)
    assert not (tmp_path / "es.csv").exists()
    m = strict_json(tmp_path / "metrics.json")
    assert m["provenance"]["status"] == "interrupted" and m["es"]["t_end_s"] == pytest.approx(part.time[-1])


def test_sigterm_is_ctrl_c_and_the_archive_folder_goes(fmus, tmp_path):
    archive = tmp_path / "c.ssp"
    packed = comanip("ssp", "pack", "--out", str(archive))
    assert packed.returncode == 0, packed.stderr
    private_tmp = tmp_path / "tmp"
    private_tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(private_tmp))
    run = OnATerminal("run", "--ssp", str(archive), "--stop-time", "20", "--mode", "es", "--no-plots",
                      "--out", str(tmp_path / "out"), env=env)
    run.wait_for(r"es\s+\[#*\s*\]\s+\d+\.\d%")
    assert any(p.name.startswith("comanip_ssp_") for p in private_tmp.iterdir())  # the archive is open
    run.proc.send_signal(signal.SIGTERM)
    status, _, err = run.finish()
    assert status == 143, err
    assert "interrupted by SIGTERM at t = " in err and "simulated so far: " in err
    assert (tmp_path / "out" / "es.partial.csv").exists() and not (tmp_path / "out" / "es.csv").exists()
    assert strict_json(tmp_path / "out" / "metrics.json")["provenance"]["status"] == "interrupted"
    assert not list(private_tmp.iterdir())  # the archive's and the FMUs' temporary folders are removed


def test_a_failing_run_in_an_archive_names_the_path_inside_it(fmus, tmp_path):
    archive = tmp_path / "c.ssp"
    assert comanip("ssp", "pack", "--out", str(archive)).returncode == 0
    out = comanip("run", "--ssp", str(archive), "--mode", "es", "--stop-time", "0.01", "--out", str(tmp_path / "o"),
                  "--set", "Controller.T0=0.02")
    assert out.returncode == 2
    assert f"{archive}!/resources/ComanipController.fmu" in out.stderr and "/comanip_ssp_" not in out.stderr


def test_the_folder_shows_one_run_only(fmus, tmp_path):
    first = comanip("run", "--stop-time", "0.05", "--out", str(tmp_path))
    assert first.returncode == 0, first.stderr
    first_id = strict_json(tmp_path / "metrics.json")["provenance"]["run_id"]
    again = comanip("run", "--stop-time", "0.05", "--mode", "es", "--no-plots", "--out", str(tmp_path),
                    "--set", "Plant.q2_0=0.5235987755982988")  # fails in es
    assert again.returncode == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["es.partial.csv", "metrics.json"]  # no old baseline.csv
    m = strict_json(tmp_path / "metrics.json")
    assert m["provenance"]["run_id"] != first_id and set(m) == {"es", "provenance"}
    refused = comanip("run", "--stop-time", "0.05", "--out", str(tmp_path), "--set", "Controller.p=0")
    assert refused.returncode == 2  # a user error leaves the previous run's files as they were
    assert strict_json(tmp_path / "metrics.json")["provenance"]["run_id"] == m["provenance"]["run_id"]


def test_a_foreign_system_gets_its_csv_and_says_what_does_not_apply(fmus, tmp_path):
    from comanip.orchestrator.system.ssd import Component, Connection, System, write_ssd

    rel = os.path.relpath(fmus["ComanipPlant"].parent, tmp_path)
    system = System(name="foreign", stop_time=0.05, step_size=1e-4)
    system.components["Arm"] = Component("Arm", f"{rel}/ComanipPlant.fmu")
    system.components["Operator"] = Component("Operator", f"{rel}/ComanipHuman.fmu")
    system.connections = [Connection("Arm", a, "Operator", a) for a in "xy"] + [
        Connection("Operator", f, "Arm", f) for f in ("F_H_x", "F_H_y")]
    ssd = write_ssd(tmp_path / "foreign.ssd", system)
    out = comanip("run", "--ssp", str(ssd), "--out", str(tmp_path / "out"))
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["metrics.json", "run.csv"]
    rows = read_csv(tmp_path / "out" / "run.csv")
    assert rows.dtype.names[0] == "time" and "Arm.x" in rows.dtype.names and len(rows) == 501
    m = strict_json(tmp_path / "out" / "metrics.json")
    assert m["run"]["status"] == "complete" and m["run"]["steps"] == 500
    assert set(m["run"]["not_applicable"]) == {"amplification_commanded", "amplification_felt", "estimate_error",
                                               "peak_F_H", "saturated_fraction", "t_within_1cm_s", "final_error_m"}
    assert "Controller.F_R_x" in m["run"]["not_applicable"]["amplification_commanded"]
    assert len(m["provenance"]["figures_skipped"]) == 4 and "figure skipped: fig8_human_force.png" in out.stdout
    applied = m["provenance"]["parameters"]["run"]
    assert applied["Arm.substeps"] == {"value": 1, "source": "the FMU's start value"}  # defaults are recorded too
    assert len(applied) == len(PLANT_PARAMETERS) + len(HUMAN_PARAMETERS)


def test_string_parameters_pass_through_set_and_ssv(tmp_path):
    from comanip.orchestrator import SSP_DIR
    from comanip.orchestrator.scenario.values import parse_assignment
    from comanip.orchestrator.system.ssd import read_ssd
    from comanip.orchestrator.system.ssv import read_ssv, write_ssv

    system = read_ssd(SSP_DIR / "comanip-hil.ssd")
    assert system.components["Controller"].connectors["host"].type == "String"
    assert parse_assignment("Controller.host=::1", system) == ("Controller.host", "::1")
    assert parse_assignment("Controller.port=5005", system) == ("Controller.port", 5005)
    path = write_ssv(tmp_path / "s.ssv", {"Controller.host": "localhost", "Controller.timeout_s": 0.5})
    assert read_ssv(path) == {"Controller.host": "localhost", "Controller.timeout_s": 0.5}


@pytest.mark.parametrize("text, value", [("10", 10), ("-3", -3), ("+7", 7), ("1.0", 1.0), (".5", 0.5),
                                         ("1e3", 1000.0), ("-2.5E-4", -2.5e-4), ("true", True), ("False", False)])
def test_values_are_read_as_fmi_ssp_and_python_users_write_them(text, value):
    from comanip.orchestrator.scenario.values import parse_value
    from comanip.orchestrator.system.ssv import parse_integer, parse_real

    got = parse_value(text)
    assert got == value and type(got) is type(value)
    if isinstance(value, int) and not isinstance(value, bool):
        assert parse_integer(text) == value
    if not isinstance(value, bool):
        assert parse_real(text) == float(value)  # an SSV Real may be spelled as an integer


@pytest.mark.parametrize("text, why", [("1_0", "is not a number"), ("1_000.5", "is not a number"),
                                       ("\uff11\uff10", "is not a number"), ("\u0661", "is not a number"),
                                       (" 10 ", "spaces around it"), ("10\n", "spaces around it"),
                                       ("0x10", "is not a number"), ("9" * 5000, "5000 characters: at most 100"),
                                       ("", "is not a number"), ("1e", "is not a number")])
def test_other_spellings_are_refused_by_name(text, why):
    """issue 24, item 10: once in the SSV reader's grammar, for --set, --start-values and SSV files alike."""
    from comanip.orchestrator.scenario.values import parse_value
    from comanip.orchestrator.system.ssv import SpellingError, parse_integer, parse_real

    for parse in (parse_value, parse_real):
        with pytest.raises(SpellingError, match=why):
            parse(text)
    with pytest.raises(SpellingError):
        parse_integer(text)
    with pytest.raises(SpellingError):
        parse_integer("1.0")  # an SSV Integer is xs:int


def test_the_h_limit_is_the_fmus_and_the_table_limit_follows_from_memory():
    from comanip.fmus.comanip_fmu_support import MAX_STEPS_PER_CALL
    from comanip.orchestrator.errors import UserError
    from comanip.orchestrator.scenario.plan import MAX_SAMPLES_PER_STEP, MAX_TABLE_BYTES, check_table, max_table_bytes

    assert MAX_SAMPLES_PER_STEP == MAX_STEPS_PER_CALL
    memory = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    assert max_table_bytes() == min(MAX_TABLE_BYTES, memory // 4)
    fit = max_table_bytes() // (19 * 8)  # rows of 19 float64 that fit
    check_table(fit - 1, 1, 19, "--stop-time X")  # n steps: n + 1 rows (the last one too)
    with pytest.raises(UserError, match=r"--stop-time X: the result table would need .* rows x 19 columns"):
        check_table(fit, 1, 19, "--stop-time X")
    check_table(1000 * (fit - 2), 1000, 19, "--stop-time X")  # recording every 1000th step fits


def test_real_time_run_is_paced(fmus, tmp_path):
    out = comanip("run", "--stop-time", "0.05", "--mode", "es", "--no-plots", "--real-time", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    m = strict_json(tmp_path / "metrics.json")["es"]
    assert m["steps"] == 500 and isinstance(m["overruns"], int) and isinstance(m["max_lag_s"], float)
    assert m["wall_time_s"] >= 500 * 1e-4  # paced: step k starts at its deadline k h; the run ends at n h


def test_a_paced_run_whose_steps_run_late_says_so_with_the_load(fmus, tmp_path):
    """h = 10 us: three pythonfmu FMUs cannot step that fast on any machine, so more than 1 % of the steps start
    more than a tenth of h late; the console and metrics.json say so, with the machine's load."""
    out = comanip("run", "--stop-time", "0.005", "--step", "1e-5", "--mode", "es", "--no-plots", "--real-time",
                  "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    m = strict_json(tmp_path / "metrics.json")["es"]
    assert m["lateness_p99_s"] > 1e-6 and m["steps"] == 500
    load = m["machine_load"]
    assert load["cpus"] == os.cpu_count() and len(load["load_average_before"]) == 3, load
    (note,) = [n for n in m["real_time_notes"] if n.startswith("more than 1% of the 500 steps")]
    assert f"load average {load['load_average_before'][0]:.2f} before the run" in note, note
    assert f"es: real time: note: {note}" in out.stdout.splitlines()


def test_progress_bar_and_status_lines_only_on_a_terminal(fmus, tmp_path):
    import io

    from comanip.orchestrator.cli.run import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Terminal(), io.StringIO()
    for stream in (tty, pipe):
        bar = Progress("es", stream)
        for k in (0, 50, 100):
            bar(k, 100)
    assert "100.0%" in tty.getvalue() and "[" in tty.getvalue() and tty.getvalue().endswith("\n")
    assert pipe.getvalue() == ""
    run = OnATerminal("run", "--mode", "es", "--stop-time", "0.05", "--out", str(tmp_path))
    status, _, err = run.finish()
    assert status == 0 and "es: loading the FMUs ..." in err and "drawing the figures ..." in err, err
    for name in FIGURE_NAMES:  # nothing changed: the paper scenario
        assert caption_of(tmp_path / name).endswith("Run: the paper scenario (no parameter changed); gauss-seidel "
                                                    "scheme (the master's host delay Controller.delay_steps = 0); "
                                                    "modes es; h = 0.0001 s, 0.05 s."), name


def test_the_first_run_says_which_fmu_it_builds_one_line_each(tmp_path):
    """An empty FMU folder (a first run): on a terminal a line per FMU as it is built, with its duration; a second
    run builds nothing and says nothing of it."""
    env = {**os.environ, "COMANIP_FMU_DIR": str(tmp_path / "fmus")}
    first = OnATerminal("run", "--mode", "es", "--stop-time", "0.01", "--no-plots", "--out", str(tmp_path / "a"),
                        env=env)
    status, _, err = first.finish()
    built = re.findall(r"building (\w+) \(FMI 2\.0\) into (\S+) \.\.\. \d+\.\d s", err)
    assert status == 0 and sorted(n for n, _ in built) == sorted(FMU_SPECS), err
    assert {folder for _, folder in built} == {str(tmp_path / "fmus")}
    assert sorted(p.name for p in (tmp_path / "fmus").glob("*.fmu")) == sorted(f"{n}.fmu" for n in FMU_SPECS)
    again = OnATerminal("run", "--mode", "es", "--stop-time", "0.01", "--no-plots", "--out", str(tmp_path / "b"),
                        env=env)
    status, _, err = again.finish()
    assert status == 0 and "building" not in err and "es: loading the FMUs ..." in err, err


def test_a_signal_after_the_simulation_keeps_the_modes_metrics(fmus, tmp_path, monkeypatch):
    """Ctrl-C while a mode's metrics are computed (its simulation done): exit 130, and metrics.json, marked
    interrupted, still holds that mode's numbers beside its CSV."""
    from comanip.orchestrator.cli import main
    from comanip.orchestrator.cosim import metrics

    real = metrics.mode_metrics

    def interrupted_metrics(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # arrives while the metrics are computed (shielded: only noted)
        return real(*args, **kwargs)

    monkeypatch.setattr(metrics, "mode_metrics", interrupted_metrics)
    status = main(["run", "--mode", "es", "--stop-time", "0.05", "--no-plots", "--out", str(tmp_path)])
    assert status == 130
    m = strict_json(tmp_path / "metrics.json")
    assert m["provenance"]["status"] == "interrupted" and (tmp_path / "es.csv").is_file()
    assert m["es"]["status"] == "complete" and m["es"]["steps"] == 500 and "amplification_felt" in m["es"]
