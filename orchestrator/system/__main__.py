"""``python -m comanip.orchestrator.system [FOLDER]``: regenerate ssp/comanip.ssd and its parameter sets.

(Or write them into FOLDER.)
"""

import sys
from pathlib import Path

from .. import SSP_DIR
from .comanip import write_ssp_folder

for path in write_ssp_folder(Path(sys.argv[1]) if len(sys.argv) > 1 else SSP_DIR):
    print(path)
