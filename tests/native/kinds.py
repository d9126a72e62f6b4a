"""The two kinds of comanip FMU the host tests run: ``pythonfmu`` (the models in Python, packaged with
pythonfmu/pythonfmu3: ``comanip build``) and ``native`` (their C99 twins: ``comanip build --native``,
docs/native-twins.md).

``fmus_of(kind, fmi)`` gives ``{model identifier: path}`` of the three models (FMI 2.0 pythonfmu: also the HIL
bridge), built once per process into the FMU cache folder ($COMANIP_FMU_DIR).  The native FMUs equal the
pythonfmu ones bit for bit on x86_64 Linux (issue 30), so every host test compares either kind with the same
reference: our master's Jacobi run of the pythonfmu FMUs.
"""

import functools

from tests.optional import unavailable

__all__ = ["KINDS", "MODELS", "fmus_of"]

KINDS = ("pythonfmu", "native")
MODELS = ("ComanipPlant", "ComanipHuman", "ComanipController")


@functools.cache
def fmus_of(kind, fmi=2):
    """``{model identifier: path of the .fmu}`` of ``kind`` ('pythonfmu' or 'native') for FMI ``fmi`` (2 or 3)."""
    if kind == "pythonfmu":
        from comanip.orchestrator.fmu_build import DEFAULT_FMU_DIR, build_fmus, fmu_paths

        if fmi == 2:
            return dict(fmu_paths())
        try:
            import pythonfmu3  # noqa: F401
        except ImportError:
            unavailable("the FMI 3.0 pythonfmu FMUs are built with pythonfmu3 (pip install pythonfmu3)")
        return {name: path for name, (path, _) in build_fmus(DEFAULT_FMU_DIR, fmi=3).items()}
    if kind == "native":
        try:
            from comanip.orchestrator.native_build import native_fmu_paths
        except ImportError as exc:
            unavailable(f"the native FMUs' build (comanip.orchestrator.native_build) cannot be imported: {exc}")
        return {name: path for name, path in native_fmu_paths(fmi).items() if name in MODELS}
    raise ValueError(f"no FMUs of kind {kind!r}")
