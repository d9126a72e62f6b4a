"""The native twins of the FMUs for the tests that run against both kinds (test helper).

``native_fmus``: a session fixture, {model identifier: path} of the native FMI 2.0 FMUs built for this machine by
``comanip.orchestrator.native_build.build_native_fmus`` into a temporary folder.  Import it into a test module
(``from tests.native_fmus import native_fmus``) to use it there.  ``KINDS``: the two kinds of FMU, for
``pytest.mark.parametrize``; the HIL bridge has no native twin.
"""

import pytest

KINDS = ("pythonfmu", "native")
NATIVE_MODELS = ("ComanipPlant", "ComanipHuman", "ComanipController")


def built_native_fmus(out_dir, fmi=2):
    """{model identifier: path} of the native FMUs of FMI version ``fmi`` built into ``out_dir`` for this machine."""
    try:
        from comanip.orchestrator.native_build import build_native_fmus, host_platform
    except ImportError as exc:
        pytest.fail(f"comanip.orchestrator.native_build.build_native_fmus is missing ({exc})")
    built = build_native_fmus(out_dir, fmi=fmi, platforms=(host_platform(),))
    return {name: (value[0] if isinstance(value, tuple) else value) for name, value in built.items()}


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory):
    return built_native_fmus(tmp_path_factory.mktemp("native-fmus"), fmi=2)
