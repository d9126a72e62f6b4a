"""Shared pieces of the host tests: the packed SSP archive and the reference run of our master."""

import shutil
import zipfile
from pathlib import Path

from orchestrator import SSP_DIR

__all__ = ["make_archive", "jacobi_reference", "H", "STEPS"]

H = 1e-4  # the system's macro step [s]
STEPS = 5000  # 0.5 s: what the host runs are compared over


def make_archive(out_path, fmu_paths):
    """The packed .ssp (SystemStructure.ssd, resources/*.fmu, resources/*.ssv, binding -> resources/paper.ssv).

    Uses ``orchestrator.ssp_archive.pack``; if that module is not importable
    (it is written concurrently), builds the same layout directly.
    """
    try:
        from orchestrator.ssp_archive import pack
    except ImportError:
        pack = None
    if pack is not None:
        return Path(pack(out_path, fmu_paths=fmu_paths))
    text = (SSP_DIR / "comanip.ssd").read_text()
    text = text.replace('source="paper.ssv"', 'source="resources/paper.ssv"')
    tmp = Path(f"{out_path}.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", text)
        for name, path in fmu_paths.items():
            z.write(path, f"resources/{name}.fmu")
        for ssv in sorted(SSP_DIR.glob("*.ssv")):
            z.write(ssv, f"resources/{ssv.name}")
    shutil.move(tmp, out_path)
    return Path(out_path)


def jacobi_reference(steps=STEPS):
    """Our fmpy master on ssp/comanip.ssd in Jacobi mode over ``steps`` macro steps (a Result, rows t_0..t_N)."""
    from orchestrator.master import CoSimulation, MasterOptions
    from orchestrator.ssd import read_ssd

    system = read_ssd(SSP_DIR / "comanip.ssd")
    with CoSimulation(system, MasterOptions(scheme="jacobi", stop_time=steps * H)) as sim:
        return sim.run()
