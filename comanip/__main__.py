"""``python -m comanip``: the ``comanip`` command."""

import sys

from comanip.orchestrator.cli import main

sys.exit(main())
