"""The project's run loop against the bare engine: ``gyromj bench`` (see gyromj/bench.py).

.venv/bin/python scripts/bench.py [SCENARIO] [--duration 3] [--repeats 5] [--sweep-runs 4] [--long 600]
"""

import sys

from gyromj.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
