"""``python -m simbench``: the simbench command line."""

import sys

from simbench.cli import main

sys.exit(main())
