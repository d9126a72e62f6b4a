"""Opening a system (an SSD, an .ssp archive, comanip's own) and knowing its FMUs, for runs and sweeps alike.

``open_system`` yields an ``OpenSystem``: the system, the system file as messages
name it, and ``show``, which maps the temporary folders an archive or an FMU is
opened in back to what the user knows ('x.ssp!resources/Plant.fmu').  An
archive is opened in a temporary folder that is removed when the context ends.
``describe_fmus`` finds every component's FMU (building comanip's own when they
are missing or stale) and reads its model description.
"""

import contextlib
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .. import SSP_DIR
from ..errors import SimulationError, UserError

__all__ = ["OpenSystem", "Fmu", "open_system", "describe_fmus", "use_native", "NATIVE_MODELS", "DEFAULT_SSD",
           "HIL_SSD"]

DEFAULT_SSD = SSP_DIR / "comanip.ssd"  # the paper scenario
HIL_SSD = SSP_DIR / "comanip-hil.ssd"  # the same with the controller through the HIL bridge


@dataclass
class OpenSystem:
    system: object  # system.ssd.System
    shown: str  # the system file as messages name it
    show: object  # callable(text) -> text with temporary paths replaced


@dataclass
class Fmu:
    """A component's FMU: its file and model description."""

    path: Path
    md: object  # fmpy ModelDescription
    shown: str  # its path as messages show it

    @property
    def variables(self):
        return {v.name: v for v in self.md.modelVariables}

    def samples_at_h(self):
        """True for an FMU that samples at its own fixed step, its Real parameter ``h`` [s] (comanip's controller)."""
        v, cs = self.variables.get("h"), self.md.coSimulation
        return (v is not None and v.causality == "parameter" and v.type == "Real" and v.unit == "s"
                and cs is not None and not cs.canHandleVariableCommunicationStepSize)


def _archive_paths(archive):
    """A function mapping the temporary folder an archive is opened in, in a message, to 'archive!'."""
    roots = {tempfile.gettempdir(), os.path.realpath(tempfile.gettempdir())}
    pattern = re.compile("|".join(re.escape(r) for r in roots) + r"/comanip_ssp_[A-Za-z0-9_]+")
    return lambda text: pattern.sub(lambda m: f"{archive}!", text)


def _extracted_fmus(show):
    """Map the folders FMUs were extracted to (master, per process) in a message to 'the FMU!'."""
    from ..cosim import master

    def sub(text):
        for (real, _, _), folder in list(getattr(master, "_EXTRACTED", {}).items()):
            folder = str(folder)
            if folder in text:
                text = text.replace(folder, f"{show(str(real))}!")
        return text

    return sub


NATIVE_MODELS = ("ComanipPlant", "ComanipHuman", "ComanipController")  # the FMUs with a native C twin


def use_native(system, components=None, option="--native"):
    """Point the components of comanip's own system at the native twins of their FMUs (docs/native-twins.md).

    ``components``: the component names to switch (None: every one whose FMU has a twin; the HIL bridge has
    none and stays).  A source ``resources/<Model>.fmu`` becomes ``resources/native/<Model>.fmu``, and
    ``resources/fmi3/<Model>.fmu`` ``resources/native/fmi3/<Model>.fmu``; ``fmu_build.find_fmu`` builds them.
    Returns the names switched.  UserError for a component that is not there or has no native twin (``option``:
    how messages name the request, ``--native`` or ``native``).
    """
    names = list(system.components) if components is None else list(components)
    switched = []
    for name in names:
        comp = system.components.get(name)
        if comp is None:
            raise UserError(f"{option} {name!r}: the system has no component {name!r} "
                            f"(it has {', '.join(system.components)})")
        source = Path(comp.source)
        native = source.parent.name == "native" or source.parent.parent.name == "native"
        twin = source.stem in NATIVE_MODELS and source.suffix == ".fmu" and (
            source.parent == Path("resources") or source.parent == Path("resources/fmi3") or native)
        if not twin:
            if components is None:
                continue  # (the bridge, another tool's FMU): it runs as it is
            raise UserError(f"{option} {name!r}: its FMU {comp.source} has no native twin (comanip's own "
                            f"{', '.join(NATIVE_MODELS)} have)")
        if not native:
            fmi3 = source.parent.name == "fmi3"
            comp.source = str(Path("resources/native") / ("fmi3" if fmi3 else "") / source.name)
        switched.append(name)
    return switched


@contextlib.contextmanager
def open_system(path=None, *, hil=False, option="--ssp", native=False, native_option="--native"):
    """Yield the ``OpenSystem`` of ``path`` (an .ssp archive or .ssd file; default comanip's paper scenario).

    ``hil``: comanip's HIL system instead (ssp/comanip-hil.ssd); ``option``: how messages name ``path``;
    ``native``: True for every component's native twin, or the component names that take theirs (comanip's
    own system only: an archive brings its FMUs; ``use_native``).
    UserError (one line) for a file that is missing, not a regular file or not a valid system.
    """
    if native and path is not None:
        raise UserError(f"{native_option} runs comanip's own system with the native FMUs: for {option} {path}, pack it "
                        "with them (comanip ssp pack --native)")
    from ..system.ssd import SSPError, read_ssd

    if hil and path is not None:
        raise UserError("--hil runs ssp/comanip-hil.ssd: do not give --ssp too")
    if path is None:
        option = "system"
    path = Path(HIL_SSD if hil else path or DEFAULT_SSD)
    if not path.exists():
        raise UserError(f"{option} {path}: no such file")
    if not path.is_file():
        from ..system.xmlsafe import file_kind

        raise UserError(f"{option} {path}: {file_kind(path.stat().st_mode)}, not a regular file")
    if path.suffix.lower() == ".ssp":
        from ..system.archive import open_ssp

        in_archive = _archive_paths(path)
        cm = open_ssp(path)
        try:
            system = cm.__enter__()
        except SSPError as exc:
            raise UserError(in_archive(str(exc))) from None
        fmus = _extracted_fmus(in_archive)
        try:
            yield OpenSystem(system, in_archive(str(system.ssd_path)), lambda text: in_archive(fmus(text)))
        except BaseException:
            if not cm.__exit__(*sys.exc_info()):
                raise
        else:
            cm.__exit__(None, None, None)
        return
    try:
        system = read_ssd(path)
    except SSPError as exc:
        raise UserError(str(exc)) from None
    if native:
        use_native(system, None if native is True else native, native_option)
    yield OpenSystem(system, str(path), _extracted_fmus(lambda text: text))


def describe_fmus(system, show=str, on_build=None):
    """{component: Fmu} of the system's components (comanip's own FMUs built if missing or stale).

    ``on_build(system)`` is called first (to say that a build may take seconds).  UserError for an
    FMU that is missing, unreadable or not a co-simulation FMU.
    """
    from ..cosim.master import resolve_fmu

    if on_build is not None:
        on_build(system)
    fmus = {}
    for name, comp in system.components.items():
        try:
            path = resolve_fmu(system, comp)
        except SimulationError as exc:
            raise UserError(show(str(exc))) from None
        fmus[name] = Fmu(Path(path), _model_description(path, name, show), show(str(path)))
    return fmus


def _model_description(path, component, show):
    from ..fmi_version import read_description as read_model_description

    try:
        md = read_model_description(str(path))
    except Exception as exc:  # fmpy: not a zip, no or a malformed modelDescription.xml, an invalid one
        text = " ".join(str(exc).split())
        raise UserError(show(f"component {component}: {path}: not a readable FMU: {text[:300]}")) from None
    if md.coSimulation is None:
        raise UserError(show(f"component {component}: {path} is not a co-simulation FMU"))
    return md
