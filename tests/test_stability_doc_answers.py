"""The answers docs/stability.md ("Time-varying loads") and the README quote for the paper's range are the
tool's: `comanip design certify --mass-range 10 50 --json` run here, each quoted number compared with its
output (a change of the analysis that moves them fails this test, not only the docs)."""

import json
import re
from pathlib import Path

import pytest
from comanip.orchestrator.cli import main

DOC = Path(__file__).resolve().parents[1] / "docs" / "stability.md"


def _quoted_row():
    """The table row of the paper's range in docs/stability.md: (growth per cycle, lo sub-range end, hi sub-range
    start, dwell time [cycles])."""
    row = next(line for line in DOC.read_text(encoding="utf-8").splitlines()
               if line.startswith("| the paper's range, comanip's master"))
    growth = float(re.search(r"grows by \*\*([0-9.]+) per cycle", row).group(1))
    lo = re.search(r"\*\*\[10, ([0-9.]+)\] kg\*\*", row).group(1)
    hi = re.search(r"\*\*\[([0-9.]+), 50\] kg\*\*", row).group(1)
    dwell = int(re.search(r"dwell time: \*\*(\d+) cycles", row).group(1))
    return growth, float(lo), float(hi), dwell


@pytest.mark.slow
def test_the_quoted_answer_for_the_papers_range_is_the_tools(capsys):
    growth, lo_end, hi_start, dwell = _quoted_row()
    assert main(["design", "certify", "--mass-range", "10", "50", "--json"]) == 1  # not certified
    d = json.loads(capsys.readouterr().out)
    assert not d["certified"]
    assert d["worst_switching"]["grows"] and round(d["worst_switching"]["growth_per_cycle"], 4) == growth
    assert d["sub_range_keeping_lo"][0] == 10.0 and round(d["sub_range_keeping_lo"][1], 2) == lo_end
    assert d["sub_range_keeping_hi"][1] == 50.0 and round(d["sub_range_keeping_hi"][0], 2) == hi_start
    assert d["dwell_time_cycles"] == dwell
