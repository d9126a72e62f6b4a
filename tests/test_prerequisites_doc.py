"""docs/prerequisites.md names every optional prerequisite the tests and CI use, and every skip points to it."""

import re
from pathlib import Path

import pytest

from tests import optional
from tests.dcp_support import SNAPSHOT as DCPLIB
from tests.native.fmucheck_support import SNAPSHOT as FMUCHECK
from tests.omsimulator_support import SNAPSHOT as OMSIMULATOR

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / optional.GUIDE).read_text()


def test_a_skip_names_the_page(monkeypatch):
    monkeypatch.delenv("COMANIP_REQUIRE_OPTIONAL", raising=False)
    with pytest.raises(pytest.skip.Exception, match=re.escape("[docs/prerequisites.md]")):
        optional.unavailable("no frobnicator (Debian: frobnicator)")


def test_every_snapshot_the_tests_build_is_listed_with_its_commit():
    for snapshot in (DCPLIB, FMUCHECK, OMSIMULATOR, "fmi-library-2.0.3", "Reference-FMUs-c8d4e6d"):
        assert f"`{snapshot}.tar.gz`" in DOC, snapshot
    for commit in re.findall(r"-([0-9a-f]{7})\b", " ".join((DCPLIB, FMUCHECK, OMSIMULATOR))):
        assert f" {commit}" in DOC, commit


def test_every_debian_package_ci_installs_is_listed():
    (packages,) = re.findall(r'^PACKAGES="([^"]+)"', (ROOT / ".ci" / "run").read_text(), re.M)
    table = " ".join(re.findall(r"^\| (`[^|]+) \|", DOC, re.M))
    missing = [p for p in packages.split() if p not in table.replace("`", " ").split()]
    assert not missing, f"{optional.GUIDE} does not list the Debian packages {missing}"
