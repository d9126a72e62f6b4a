"""Each rule in one place (issue 31, item 4): the default macro step, the whole-step tolerance, XML safety.

* The default macro step is ``plant.time_grid.MACRO_STEP``: no module of the FMU side or of the orchestrator
  spells 1e-4 as a value (a default argument, a dataclass field, a table entry, an assignment) any more.
* The whole-step tolerance is the time grid's: ``plant.validation.require_multiple_of_step`` accepts what
  ``time_grid.steps_in`` calls one step and refuses what it does not.
* The dcpx reader (``hil_link.dcp.dcpx.read``) parses by the one XML rule (``plant.xmlsafe``): no DTD or
  entity, no FIFO or device read.
"""

import ast
import os
from pathlib import Path

import pytest
from comanip.hil_link.dcp import dcpx
from comanip.plant import time_grid
from comanip.plant.validation import ParameterError, require_multiple_of_step

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("plant", "controller", "fmus", "hil_link", "orchestrator")


def _literal_steps(path):
    """Lines where 1e-4 is a value: a default, a field, an assignment, a keyword or a table entry."""
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        values = []
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            values = node.args.defaults + [d for d in node.args.kw_defaults if d is not None]
        elif isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            values = [node.value]
        elif isinstance(node, ast.keyword):
            values = [node.value]
        elif isinstance(node, ast.Tuple) and node.elts and isinstance(node.elts[0], ast.Constant):
            values = node.elts[:1]  # a (default, unit, text) table entry
        for v in values:
            if isinstance(v, ast.Constant) and v.value == 1e-4 and not isinstance(v.value, bool):
                yield v.lineno


def test_the_default_macro_step_is_one_constant():
    found = [f"{p.relative_to(ROOT)}:{line}" for folder in FOLDERS for p in sorted((ROOT / folder).rglob("*.py"))
             for line in _literal_steps(p) if p != ROOT / "plant" / "time_grid.py"]
    assert not found, f"1e-4 spelled as a value (use plant.time_grid.MACRO_STEP): {found}"
    assert time_grid.MACRO_STEP == 1e-4


@pytest.mark.parametrize("factor", [1.0, 1 + 0.5e-9, 1 - 0.5e-9, 1 + 5e-9, 1 + 1e-6, 3.0, 3 * (1 + 5e-9)])
def test_a_whole_number_of_steps_is_the_time_grids_rule(factor):
    h = time_grid.MACRO_STEP
    value = factor * h
    grid = time_grid.steps_in(value, h)
    try:
        n = require_multiple_of_step("T", value, h)
    except ParameterError:
        n = None
    assert n == grid, (factor, n, grid)


def test_the_time_grid_refuses_a_step_whose_count_is_not_finite():
    assert time_grid.steps_in(float("nan"), 1e-4) is None
    assert time_grid.steps_in(1e308, 1e-4) is None


_DCPX_ENTITIES = (b'<?xml version="1.0"?>\n<!DOCTYPE lol [<!ENTITY lol "lol">]>\n'
                  b'<dcpSlaveDescription dcpMajorVersion="1" dcpMinorVersion="0" dcpSlaveName="&lol;"/>\n')


def test_dcpx_refuses_entities(tmp_path):
    path = tmp_path / "lol.dcpx"
    path.write_bytes(_DCPX_ENTITIES)
    with pytest.raises(dcpx.DcpxError, match="DOCTYPE/ENTITY"):
        dcpx.read(path)
    with pytest.raises(dcpx.DcpxError, match="DOCTYPE/ENTITY"):
        dcpx.read(_DCPX_ENTITIES)


def test_dcpx_refuses_a_fifo_without_blocking(tmp_path):
    fifo = tmp_path / "slave.dcpx"
    os.mkfifo(fifo)
    with pytest.raises(dcpx.DcpxError, match="a FIFO, not a regular file"):
        dcpx.read(fifo)


def test_dcpx_refuses_xml_nested_too_deeply(tmp_path):
    path = tmp_path / "deep.dcpx"
    path.write_bytes(b"<dcpSlaveDescription>" + b"<a>" * 100 + b"</a>" * 100 + b"</dcpSlaveDescription>")
    with pytest.raises(dcpx.DcpxError, match="nested deeper"):
        dcpx.read(path)
