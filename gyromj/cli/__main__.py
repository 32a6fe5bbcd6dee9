"""``python -m gyromj.cli``: the same as ``python -m gyromj`` and the ``gyromj`` command."""

import sys

from gyromj.cli import main

sys.exit(main())
