"""The Python API's part of the hostile gallery (tests/gallery/api_cases.py), and its numpy scalars.

Every case raises one ``comanip.UserError`` (one line, naming the keyword), nothing else, and leaves the
user's files as they were, with nothing written beside them.
"""

import numpy as np
import pytest

import comanip
from tests.gallery.api_cases import CASES, USER_FILES


def _contents(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_api_case(fmus, case, tmp_path, monkeypatch):
    for name, text in USER_FILES.items():
        (tmp_path / name).write_text(text)
    monkeypatch.chdir(tmp_path)
    before = _contents(tmp_path)
    with pytest.raises(comanip.UserError) as caught:
        comanip.simulate(**case["kwargs"])
    message = str(caught.value)
    assert "\n" not in message, message
    assert "--" not in message.split(":")[0], message  # the keyword as written, not a CLI flag
    for word in case["words"]:
        assert word in message, (word, message)
    assert _contents(tmp_path) == before  # every file of the user's there, unchanged; nothing written beside them


def test_numpy_scalars_are_taken_as_python_numbers(fmus, tmp_path, monkeypatch):
    """np.int64 for an Integer (was refused), np.float64 for a Real, np.bool_ nowhere a number is wanted."""
    monkeypatch.chdir(tmp_path)
    given = comanip.simulate(stop_time=np.float64(0.01), output_every=np.int64(1),
                             parameters={"Plant.substeps": np.int64(2), "Controller.Phi": np.float64(2.0)})
    plain = comanip.simulate(stop_time=0.01, output_every=1, parameters={"Plant.substeps": 2, "Controller.Phi": 2.0})
    applied = given.applied["es"]
    assert applied["Plant.substeps"]["value"] == 2 and type(applied["Plant.substeps"]["value"]) is int
    assert np.array_equal(given.results["es"]["Plant.x"], plain.results["es"]["Plant.x"])
    with pytest.raises(comanip.UserError, match=r"stop_time=.*not bool"):
        comanip.simulate(stop_time=np.bool_(True))
    assert list(tmp_path.iterdir()) == []


def test_the_gallery_has_a_case_for_each_argument():
    named = {w.split("=")[0].split("[")[0].split(" ")[0] for c in CASES for w in c["words"][:1]}
    assert {"ssv", "stop_time", "step", "output_every", "parameters", "ssp", "mode"} <= named, named
