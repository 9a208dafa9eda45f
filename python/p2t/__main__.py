"""``python -m p2t``: see :mod:`p2t.cli`."""

import sys

from .cli import main

sys.exit(main())
