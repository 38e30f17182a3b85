"""``python -m warp_percussion.cli``: the ``warp-percussion`` command."""

import sys

from .main import main

sys.exit(main())
