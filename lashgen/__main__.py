"""``python -m lashgen``: the command line (same as the ``lashgen`` script)."""

import sys

from lashgen.cli import main

sys.exit(main())
