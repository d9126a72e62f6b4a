"""Every command's --help as a terminal shows it: no reStructuredText markup; `sweep plot --help` is the plot's."""

import pytest
from comanip.orchestrator.cli import COMMANDS, main


def _help(capsys, *argv):
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--help"])
    assert stop.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_commands_help_has_no_double_backticks(capsys, command):
    text = _help(capsys, command)
    assert f"comanip {command}" in text and "``" not in text, text


def test_sweep_plot_help_is_the_plots(capsys):
    text = _help(capsys, "sweep", "plot")
    assert text.startswith("usage: comanip sweep plot TABLE [--metric NAME]")
    assert "--metric NAME" in text and "--figure FILE" in text
    assert "--resume" not in text and "--workers" not in text and "``" not in text


def test_sweep_help_is_the_sweeps(capsys):
    text = _help(capsys, "sweep")
    assert "--resume" in text and "--metric NAME" in text and "``" not in text
