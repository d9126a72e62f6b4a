"""The co-simulation side: fmpy master, SSP read/write, FMU build, results, plots and the ``comanip`` CLI."""

from pathlib import Path

__all__ = ["REPO_ROOT", "FMU_SOURCES", "SSP_DIR"]

REPO_ROOT = Path(__file__).resolve().parent.parent
FMU_SOURCES = REPO_ROOT / "fmus"
SSP_DIR = REPO_ROOT / "ssp"
