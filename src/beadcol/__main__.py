"""``python -m beadcol``: the command line."""

import sys

from beadcol.cli import main

sys.exit(main())
