"""The layering: FMU-side code needs nothing but a Python 3 standard library (docs/code-map.md).

It runs inside the FMUs, which carry their own copies of it, in hosts that may
have no Python packages at all (and an FMU that imports numpy aborts when a
native host unloads it).  So every import of every module, at any depth (also
inside functions), must be of the standard library or of what the folder may
use: ``plant/`` nothing else; ``controller/`` outside ``design/`` also
``plant``; ``hil_link/`` nothing else but ``plant/errors.py``
(``comanip.Error``), ``plant/time_grid.py`` and ``plant/xmlsafe.py`` (the dcpx files' XML rule);
``fmus/`` pythonfmu or pythonfmu3 (each FMU carries its own: FMI 2.0 or 3.0).
And the control law never imports its design tools (numpy, scipy, cvxpy).
Every import is resolved to its absolute name under ``comanip`` (the folders are
its sub-packages, pyproject.toml), relative ones included.
"""

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

ALLOWED = {  # folder -> the packages besides the standard library its modules may import
    "plant": {"comanip.plant"},
    "controller": {"comanip.plant", "comanip.controller"},
    # comanip.Error (the base of its exceptions), the time grid (the default macro step), the one XML rule (dcpx)
    "hil_link": {"comanip.hil_link", "comanip.plant.errors", "comanip.plant.time_grid", "comanip.plant.xmlsafe"},
    "fmus": {"pythonfmu", "pythonfmu3"},
}


def _modules(folder):
    for path in sorted((ROOT / folder).rglob("*.py")):
        if folder == "controller" and path.relative_to(ROOT / folder).parts[0] == "design":
            continue
        yield path


def _package_of(path):
    """The dotted package a module of the tree belongs to: plant/arm.py -> 'comanip.plant'."""
    parts = path.relative_to(ROOT).parent.parts
    return ".".join(("comanip", *parts))


def _imports(path):
    """(line, absolute imported name) of every import in the module; relative ones resolved under comanip."""
    package = _package_of(path)
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                up = package.split(".")
                assert node.level <= len(up), f"{path}:{node.lineno} imports above comanip"
                base = ".".join(up[: len(up) - node.level + 1] + ([node.module] if node.module else []))
                yield node.lineno, base
                yield from ((node.lineno, f"{base}.{a.name}") for a in node.names)  # 'from . import x' names x
            else:
                yield node.lineno, node.module


@pytest.mark.parametrize("folder", sorted(ALLOWED))
def test_fmu_side_code_imports_only_the_standard_library(folder):
    modules = list(_modules(folder))
    assert modules
    bad = []
    for path in modules:
        for line, name in _imports(path):
            top = name.split(".")[0]
            if top in sys.stdlib_module_names or any(name == a or name.startswith(a + ".") for a in ALLOWED[folder]):
                continue
            bad.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("folder", ["plant", "controller", "hil_link"])
def test_fmu_side_packages_import_each_other_relatively(folder):
    """An FMU imports its copy of comanip under a name of its own (comanip_fmu_support._import_private):
    an absolute 'comanip.plant' there would reach the host's comanip, or none."""
    bad = []
    for path in _modules(folder):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
            bad += [f"{path.relative_to(ROOT)}:{node.lineno} imports {n}" for n in names
                    if n == "comanip" or n.startswith("comanip.")]
    assert not bad, "\n".join(bad)


def test_the_control_law_never_imports_its_design_tools():
    for path in _modules("controller"):
        for line, name in _imports(path):
            assert not name.startswith("comanip.controller.design"), f"{path.relative_to(ROOT)}:{line} imports {name}"


def test_relative_imports_resolve_as_the_package_sees_them():
    """The resolver this test relies on: controller/controller.py's '..plant.arm' is comanip.plant.arm."""
    names = {n for _, n in _imports(ROOT / "controller" / "controller.py")}
    assert "comanip.plant.arm" in names and "comanip.controller.estimator" in names


# each may import those after it, never those before
ORCHESTRATOR_LEVELS = ("cli", "sweep", "session", "design", "scenario", "hil", "cosim", "system")


def _orchestrator_package(name):
    """The orchestrator sub-package an absolute import names ('comanip.orchestrator.cosim.x': 'cosim'), or None."""
    parts = name.split(".")
    return parts[2] if parts[:2] == ["comanip", "orchestrator"] and len(parts) > 2 else None


@pytest.mark.parametrize("package", ORCHESTRATOR_LEVELS[1:])
def test_orchestrator_packages_import_downward_only(package):
    above = ORCHESTRATOR_LEVELS[: ORCHESTRATOR_LEVELS.index(package)]
    for path in sorted((ROOT / "orchestrator" / package).rglob("*.py")):
        for line, name in _imports(path):
            assert _orchestrator_package(name) not in above, f"{path.relative_to(ROOT)}:{line} imports {name}"


@pytest.mark.parametrize("package", ["design", "session"])
def test_the_library_packages_neither_parse_a_command_line_nor_print(package):
    """The CLI parses and prints (docs/design.md, "The run session"); the library takes keyword arguments and
    returns what it found: no argparse, no print()."""
    bad = []
    for path in sorted((ROOT / "orchestrator" / package).rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        bad += [f"{path.relative_to(ROOT)}:{line} imports argparse" for line, name in _imports(path)
                if name == "argparse"]
        bad += [f"{path.relative_to(ROOT)}:{node.lineno} calls print()" for node in ast.walk(tree)
                if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print"]
    assert not bad, "\n".join(bad)
