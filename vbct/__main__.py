"""``python3 -m vbct ...``: the same command line as the ``vbct`` script (vbct/cli.py)."""

import sys

from vbct.cli import main

sys.exit(main())
