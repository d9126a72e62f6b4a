"""Optional prerequisites of some tests: skipped with a reason on a machine without them, required in CI.

``.ci/run`` sets ``COMANIP_REQUIRE_OPTIONAL=1``: a missing prerequisite then fails the test
instead of skipping it, so a green CI cannot hide a missing install step.
"""

import importlib
import os
import shutil

import pytest

__all__ = ["required", "unavailable", "import_optional", "c_compiler"]


def required():
    """True in CI: optional prerequisites must be there."""
    return os.environ.get("COMANIP_REQUIRE_OPTIONAL") == "1"


GUIDE = "docs/prerequisites.md"  # every optional prerequisite: where it comes from, how to provide it


def unavailable(reason):
    """Skip with ``reason`` (which says what to install) and the page that lists every prerequisite, or fail
    when prerequisites are required."""
    reason = f"{reason} [{GUIDE}]"
    if required():
        pytest.fail(f"COMANIP_REQUIRE_OPTIONAL=1 but {reason}")
    pytest.skip(reason)


def import_optional(name, install):
    """Import module ``name``, or skip/fail naming ``install``.

    A native extension whose shared library is missing raises OSError, not ImportError
    (``import ecospy`` without Debian's libtbb12), so both count as "not installed".
    """
    try:
        return importlib.import_module(name)
    except (ImportError, OSError) as exc:
        unavailable(f"{name} cannot be imported ({type(exc).__name__}: {exc}); install {install}")


def c_compiler():
    """The C compiler the FMU build uses ($CC, else cc), or skip/fail naming it."""
    cc = os.environ.get("CC", "cc")
    path = shutil.which(cc)
    if path is None:
        unavailable(f"no C compiler {cc!r} on PATH (the FMU build uses $CC, else cc; Debian: gcc)")
    return path
