"""Every study of the paper and a report against its claims: ``gyromj reproduce`` (see gyromj/reproduce.py).

.venv/bin/python scripts/reproduce_paper.py --out reproduction [--quick]
"""

import sys

from gyromj.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", *sys.argv[1:]]))
