"""``python -m comanip.orchestrator.cli`` (or ``python -m comanip``): the ``comanip`` command."""

import sys

from . import main

sys.exit(main())
