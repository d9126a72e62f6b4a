"""Build the API reference from the docstrings with pdoc, every warning an error.

    python docs/build_api.py [OUT]          # default: build/api (HTML; open OUT/index.html)

Documented: ``comanip`` (``simulate``, ``Outcome``, the errors), the design tools (``comanip.controller.design``
and its modules) and the orchestrator's library packages (``comanip.orchestrator``: the run as a library,
the co-simulation master, the system and SSP files, sweeps, the FMU builds, errors, files). Left out: the
command line (``comanip.orchestrator.cli``: ``comanip --help`` and docs/commands.md document it), the
benchmarks' modules, and the FMU-side packages, which the FMUs carry (docs/code-map.md). CI runs this after
the tests (.ci/run); tests/test_api_docs.py builds it too. The page that explains it: docs/api.md.
"""

import re
import sys
import warnings
from pathlib import Path

__all__ = ["PACKAGES", "LEFT_OUT", "DocWarnings", "modules", "build", "main"]

# the packages documented with all their submodules, and the modules left out
PACKAGES = ("comanip.controller.design", "comanip.orchestrator")
LEFT_OUT = r".*(comanip\.orchestrator\.cli(\.|$)|\.bench$|\.__main__$)"


def modules():
    """pdoc's module specifications: ``comanip`` itself, every module of ``PACKAGES`` (pdoc walks only the
    submodules a package's ``__all__`` names, so each module not yet walked is named), then the exclusion."""
    import importlib
    import pkgutil

    from pdoc.extract import walk_specs

    specs, covered = [], set()
    names = ["comanip"]
    for package in PACKAGES:
        names += [package] + [m.name for m in pkgutil.walk_packages(importlib.import_module(package).__path__,
                                                                    package + ".")]
    for name in names:
        if name not in covered and not re.match(LEFT_OUT, name):
            specs.append(name)
            covered.update(walk_specs([name]))
    return [*specs, "!" + LEFT_OUT]


class DocWarnings(Exception):
    """pdoc warned: the docstrings (or what pdoc could not import) it names must be fixed."""


def _resolve_lazy_names():
    """Load ``comanip``'s lazy names (``simulate``, the errors, ``__version__``: its module ``__getattr__``) into
    the module, where pdoc looks for them; importing ``comanip`` elsewhere stays as light as before."""
    import comanip

    for name in comanip.__all__:
        setattr(comanip, name, getattr(comanip, name))


def build(out, specs=None):
    """Render ``specs`` (default ``modules()``) as HTML into the folder ``out``; raise DocWarnings listing every
    warning pdoc gave."""
    import pdoc
    import pdoc.render

    pdoc.render.configure(docformat="restructuredtext", footer_text="comanip", show_source=False)
    _resolve_lazy_names()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*(specs or modules()), output_directory=Path(out))
    problems = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    if problems:
        raise DocWarnings(f"pdoc gave {len(problems)} warning(s):\n" + "\n".join(problems))
    return Path(out)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0] if argv else "build/api")
    try:
        build(out)
    except DocWarnings as exc:
        print(exc, file=sys.stderr)
        return 1
    pages = sum(1 for _ in out.rglob("*.html"))
    print(f"API reference: {out / 'index.html'} ({pages} pages)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
