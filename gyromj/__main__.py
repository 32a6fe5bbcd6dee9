"""``python -m gyromj``: the same as the ``gyromj`` command."""

import sys

from gyromj.cli import main

sys.exit(main())
