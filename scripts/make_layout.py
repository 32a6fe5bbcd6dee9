"""Write the Foxglove / Lichtblick layout (gyromj.foxlayout) to foxglove/gyromj-layout.json.

    .venv/bin/python scripts/make_layout.py [--out FILE]

It replaces the committed file (which is made here: tests check the two are the same).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gyromj.foxlayout import layout
from gyromj.outputs import write_text

LAYOUT_FILE = Path(__file__).resolve().parent.parent / "foxglove" / "gyromj-layout.json"


def layout_text() -> str:
    return json.dumps(layout(), indent=1, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=LAYOUT_FILE)
    out = parser.parse_args().out
    write_text(out, layout_text(), force=True)
    print(f"wrote {out}")
