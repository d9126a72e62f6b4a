"""`comanip info`: parameters with defaults, units, ranges and descriptions, inputs, outputs, capabilities."""

import json
import re
import subprocess
import sys

from comanip.plant.parameters import PLANT_PARAMETERS

COMANIP = [sys.executable, "-m", "comanip"]


def comanip(*args):
    return subprocess.run([*COMANIP, *args], capture_output=True, text=True, timeout=300)


def _json(*args):
    out = comanip(*args, "--json")
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)["components"]


def test_a_component_of_the_paper_system_as_json(fmus):
    (ctrl,) = _json("info", "Controller")
    assert ctrl["component"] == "Controller" and ctrl["model_identifier"] == "ComanipController"
    assert ctrl["fmu"].endswith("ComanipController.fmu") and ctrl["fmi_version"] == "2.0"
    assert ctrl["capabilities"]["canHandleVariableCommunicationStepSize"] is False  # it samples at its h
    assert ctrl["capabilities"]["canGetAndSetFMUstate"] is True and "linux64" in ctrl["platforms"]
    assert ctrl["default_experiment"] == {"start_time_s": 0.0, "stop_time_s": 10.0, "step_size_s": 1e-4,
                                          "tolerance": None}
    params = {p["name"]: p for p in ctrl["parameters"]}
    assert params["Phi"]["start"] == 3.0 and params["Phi"]["unit"] == "1" and params["Phi"]["variability"] == "tunable"
    assert params["p"]["type"] == "Integer" and (params["p"]["min"], params["p"]["max"]) == (1, 5)
    assert params["T0"]["unit"] == "s" and "estimation window" in params["T0"]["description"]
    assert params["mode"]["system_value"] == 1 and params["mode"]["system_source"].endswith("paper.ssv")
    assert "system_value" not in params["delay_steps"]  # the host's, not the scenario's
    inputs = {i["name"]: i for i in ctrl["inputs"]}
    assert inputs["q2"]["start"] > 2.0 and inputs["q2"]["connected"] and inputs["dq1"]["unit"] == "rad/s"
    assert [o["name"] for o in ctrl["outputs"]] == ["tau1", "tau2", "F_hat_x", "F_hat_y", "F_R_x", "F_R_y", "phase"]


def test_every_component_as_text(fmus):
    out = comanip("info")
    assert out.returncode == 0, out.stderr
    for comp in ("Plant", "Human", "Controller"):
        assert re.search(rf"^{comp}: .*Comanip{comp}\.fmu$", out.stdout, re.M)
    assert re.search(r"^\s+substeps\s+Integer\s+1\s+1\s+\[1, 1000\]\s+fourth-order", out.stdout, re.M)
    assert re.search(r"^\s+F_max\s+Real\s+100\s+100\s+N\s+>= 0\s+saturation", out.stdout, re.M)
    assert "canHandleVariableCommunicationStepSize no" in out.stdout and "(runs on this host)" in out.stdout


def test_an_fmu_file_and_an_archive(fmus, tmp_path):
    (plant,) = _json("info", str(fmus["ComanipPlant"]))
    assert plant["component"] is None and [p["name"] for p in plant["parameters"]] == list(PLANT_PARAMETERS)
    assert all("system_value" not in p for p in plant["parameters"])
    archive = tmp_path / "c.ssp"
    assert comanip("ssp", "pack", "--out", str(archive)).returncode == 0
    (human,) = _json("info", "--ssp", str(archive), "Human")
    assert human["fmu"] == f"{archive}!/resources/ComanipHuman.fmu"  # the path inside the archive
    assert {p["name"] for p in human["parameters"]} == {"K", "T_z", "T_p", "F_max", "dx_d", "dy_d", "t_move"}
