"""pythonfmu and pythonfmu3 pinned to the versions comanip's workarounds were made for (issue 31, item 5).

comanip's FMUs rely on internals of the pythonfmu wrappers (a reference findClass over-releases, the script
run twice, the PyState written after it was freed, pythonfmu3's signed value references, ...:
``fmus/comanip_fmu_support.WORKAROUNDS``).  pyproject.toml pins both packages to the ranges of
``WORKAROUND_VERSIONS``; these tests hold the pin and the ranges equal, and fail on an installed version
outside them with a message saying what to re-check before the pin may move.
"""

import re
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the support module as the installed package holds it (what the FMUs carry; it imports pythonfmu itself)
import comanip.fmus.comanip_fmu_support as support  # noqa: E402

PACKAGES = ("pythonfmu", "pythonfmu3")


def _toml():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    return tomllib


def _requirement(name):
    deps = _toml().loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    found = [d for d in deps if re.match(rf"{name}\s*[<>=!~]", d)]
    assert len(found) == 1, (name, deps)
    return found[0][len(name):].replace(" ", "")


def _version(text):
    return tuple(int(p) for p in text.split("."))


def _shown(v):
    return ".".join(map(str, v))


@pytest.mark.parametrize("name", PACKAGES)
def test_the_pin_is_the_range_the_workarounds_were_made_for(name):
    low, high = support.WORKAROUND_VERSIONS[name]
    wanted = f"=={_shown(low)}" if low == high else f">={_shown(low)},<={_shown(high)}"
    assert _requirement(name) == wanted, (f"pyproject.toml asks for {name}{_requirement(name)}, comanip_fmu_support."
                                          f"WORKAROUND_VERSIONS says {wanted}: give both the same range")
    assert support.WORKAROUNDS[name], name


@pytest.mark.parametrize("name", PACKAGES)
def test_the_installed_version_is_one_the_workarounds_were_made_for(name):
    installed = metadata.version(name)
    low, high = support.WORKAROUND_VERSIONS[name]
    recheck = "; ".join(support.WORKAROUNDS[name])
    assert low <= _version(installed) <= high, (
        f"{name} {installed} is installed, but comanip's workarounds were made for {_shown(low)} to {_shown(high)}: "
        f"re-check each against {name} {installed}'s sources ({recheck}), then move WORKAROUND_VERSIONS "
        "(fmus/comanip_fmu_support.py) and the pin in pyproject.toml together")


def test_the_findclass_workaround_covers_the_pinned_versions():
    """_give_back_findclass_reference applies to 0.6.4-0.7.0 (where findClass over-releases): the pin lies within."""
    lo, hi = support.FINDCLASS_OVERRELEASES
    low, high = support.WORKAROUND_VERSIONS["pythonfmu"]
    assert lo <= low and high <= hi, (lo, hi, low, high)
