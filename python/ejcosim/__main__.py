"""``python -m ejcosim``: see :mod:`ejcosim.cli.main`."""

import sys

from ejcosim.cli.main import main

sys.exit(main())
