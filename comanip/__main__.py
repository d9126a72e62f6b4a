"""``python -m comanip``: the ``comanip`` command."""

import sys

from comanip.command import main

sys.exit(main())
