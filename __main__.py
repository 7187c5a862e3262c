"""``python -m beadcol``: the command line."""

import sys

from beadcol.harness.cli import main

sys.exit(main())
