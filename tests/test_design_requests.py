"""The design commands as a library (orchestrator/design): keyword arguments in, an Answer out; its refusals
name the arguments as a Python caller wrote them; ``comanip design`` prints exactly that answer."""

import json

import pytest
from comanip.orchestrator.cli import main
from comanip.orchestrator.design import requests
from comanip.orchestrator.errors import UserError


@pytest.mark.parametrize(
    "call, kwargs, start",
    [
        (requests.floquet, {"model_error": 0.0}, "model_error 0: must be > 0"),
        (requests.floquet, {"delay_steps": -1}, "delay_steps and compensation: integers >= 0"),
        (requests.floquet, {"pose": "nowhere"}, "pose 'nowhere': 'target', 'initial' or Q1,Q2"),
        (requests.floquet, {"set": ["Plant.m_final=20"], "mass": 30.0}, "Plant.m_final = 20 kg and mass 30"),
        (requests.floquet, {"mass": -1.0}, "mass -1: must be > 0 kg"),
        (requests.certify, {"mass_range": (5.0, 1.0)}, "mass_range 5 1: expected 0 < MLO < MHI"),
        (requests.certify, {"mass_range": (1.0, 5.0), "grid": 1}, "grid and gain_grid: at least 2 points"),
        (requests.sample, {"gains": "1e5,x"}, "gains '1e5,x': K_1 = 'x' is not a number"),
        (requests.sample, {"step": 2e-4, "set": ["Controller.h=1e-4"]}, "Controller.h = 0.0001 s and step 0.0002"),
        (requests.sample, {"delay_steps": "0,x"}, "delay_steps '0,x': 'x' is not an integer in [0, 16]"),
    ],
)
def test_refusals_name_the_keyword_arguments(call, kwargs, start):
    with pytest.raises(UserError) as caught:
        call(**kwargs)
    message = str(caught.value)
    assert message.startswith(start) and "--" not in message and "\n" not in message


def test_the_cli_names_its_flags_for_the_same_refusal(capsys):
    assert main(["design", "floquet", "--set", "Plant.m_final=20", "--mass", "30"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err == "comanip design: error: Plant.m_final = 20 kg and --mass 30: give one of them\n"


def test_a_bad_pose_on_the_command_line_is_one_line_exit_2(capsys):
    assert main(["design", "certify", "--mass-range", "1", "5", "--pose", "up"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err == "comanip design: error: --pose 'up': 'target', 'initial' or Q1,Q2 [rad]\n"


@pytest.mark.parametrize("argv, kwargs", [
    (["cycle", "--T", "0.02", "--T0", "0.012", "--Phi", "2"], {"T": 0.02, "T0": 0.012, "Phi": 2.0}),
    (["analyze", "--gains", "1e5,0,0"], {"gains": [1e5, 0, 0]}),
    (["sample", "--gains", "1e5,-5", "--mass", "8", "20", "--delay-steps", "0,1"],
     {"gains": (1e5, -5), "mass": (8.0, 20.0), "delay_steps": [0, 1]}),
])
def test_the_command_prints_the_answer_the_library_gives(capsys, argv, kwargs):
    answer = requests.__dict__[argv[0]](**kwargs)
    assert main(["design", *argv]) == answer.status
    assert capsys.readouterr().out == answer.text + "\n"
    assert main(["design", *argv, "--json"]) == answer.status
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(answer.result))


def test_an_uncertified_analysis_is_answered_and_its_ssv_refused(tmp_path):
    path = tmp_path / "gains.ssv"
    answer = requests.analyze(gains="1e5,0,0", write_ssv=path)
    assert answer.status == 1 and answer.result["certified"] is False and "NO" in answer.text
    assert isinstance(answer.refused, UserError) and str(answer.refused).startswith(f"not writing {path}")
    assert answer.wrote == [] and not path.exists()


def test_a_certified_analysis_writes_its_ssv(tmp_path):
    path = tmp_path / "gains.ssv"
    answer = requests.analyze(gains=[1e5, -5], mass=(10, 50), write_ssv=path)
    assert answer.status == 0 and answer.refused is None and answer.wrote == [path]
    from comanip.orchestrator.system.ssv import read_ssv

    assert read_ssv(path) == requests.ssv_values([1e5, -5.0], 10, 50)
