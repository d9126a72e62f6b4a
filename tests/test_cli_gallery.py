"""The command line's part of the malformed-input gallery: the table's own checks.

The cases (tests/gallery/cli_cases.py) run in tests/test_malformed_gallery.py, through
tests/gallery/cli_runner.py, beside the archive and FMU cases.
"""

from tests.gallery.cli_cases import CASES, KEEPS


def test_the_gallery_has_enough_cases_and_each_names_something():
    assert len(CASES) >= 25
    for case in CASES:
        assert case["words"] and all(isinstance(w, str) and w for w in case["words"]), case["id"]
        assert case["status"] == 2, case["id"]  # every case here is a user error


def test_the_runs_beside_the_users_files_succeed():
    assert len(KEEPS) >= 2
    for case in KEEPS:
        assert case["status"] == 0 and case["files"] and case["words"], case["id"]
