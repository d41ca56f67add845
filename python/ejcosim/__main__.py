"""``python -m ejcosim``: see :mod:`ejcosim.cli`."""

import sys

from .cli import main

sys.exit(main())
