"""``python -m agn_lite``: see :mod:`agn_lite.cli`."""

import sys

from .cli import main

sys.exit(main())
