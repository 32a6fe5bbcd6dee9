"""Record the golden summaries that tests/test_assembly.py compares a run's with, or show how far runs
are from them (docs/goldens.md).

    .venv/bin/python scripts/record_goldens.py tests/data/summaries-after-CHANGE    # record (~20 s)
    .venv/bin/python scripts/record_goldens.py DIR --force                          # replace DIR's files
    OPENBLAS_CORETYPE=Sandybridge .venv/bin/python scripts/record_goldens.py /tmp/spread/sandybridge
    .venv/bin/python scripts/record_goldens.py --diff /tmp/spread/*                 # each DIR against the goldens

Records the test's own commands (RUNS in tests/test_assembly.py: release, conical-scan and 5 s of
battlefield, at the timestep and on the launcher the goldens were recorded with) and writes each one's
--summary-json as DIR/NAME.json. A file that exists is kept unless --force; each is written under a
temporary name beside it and renamed when complete. --set adds overrides to every command (a measurement
of what a change of the physics moves; never for goldens). Needs the test extras ('.[test]').

--diff prints, for each DIR, each key group's largest absolute and relative difference from the goldens
the test composes (the first recording with the keys later fixes moved), with the leaf where it is largest,
the test's tolerance for it, and whether the test would pass.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _test_module():
    """tests/test_assembly.py, whose RUNS, goldens and tolerances these are (one place for each)."""
    sys.path.insert(0, str(REPO / "tests"))
    import test_assembly

    return test_assembly


def record(out: Path, names: list[str], extra: list[str], force: bool) -> int:
    from gyromj.cli import main as gyromj_main

    runs = _test_module().RUNS
    out.mkdir(parents=True, exist_ok=True)
    targets = {name: out / f"{name}.json" for name in names}
    existing = [str(path) for path in targets.values() if path.exists()]
    if existing and not force:
        print(f"record_goldens: {', '.join(existing)} exist; --force replaces them", file=sys.stderr)
        return 2
    overrides = [arg for item in extra for arg in ("--set", item)]
    for name, path in targets.items():
        # beside the destination, under a name .gitignore keeps out (".*.tmp"), renamed once complete
        fd, partial = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".json.tmp")
        os.close(fd)
        try:
            code = gyromj_main(["run", *runs[name], *overrides, "--no-log", "--summary-json", partial, "--force"])
            if code != 0:
                print(f"record_goldens: gyromj run {name} exited {code}; {path} unchanged", file=sys.stderr)
                return code
            json.loads(Path(partial).read_text())  # a complete JSON document, or no rename
            os.replace(partial, path)
        finally:
            Path(partial).unlink(missing_ok=True)
        print(f"recorded {path}")
    return 0


def diff(dirs: list[Path]) -> int:
    t = _test_module()
    worst = 0
    for folder in dirs:
        print(f"== {folder}")
        for name in t.RUNS:
            path = folder / f"{name}.json"
            if not path.exists():
                continue
            expected, changed = t.golden(name)
            groups: dict[str, tuple[float, float, str]] = {}
            for leaf, want, got in t.float_leaves(expected, json.loads(path.read_text()), changed):
                group = t.tolerance_key(leaf)
                error = abs(got - want)
                rel = error / abs(want) if want else (0.0 if error == 0 else float("inf"))
                a, r, at = groups.get(group, (0.0, 0.0, leaf))
                groups[group] = (max(a, error), max(r, rel), leaf if rel >= r else at)
            failures = t.beyond_tolerance(expected, json.loads(path.read_text()), changed)
            worst = max(worst, len(failures))
            print(f"  {name}: {'passes' if not failures else f'FAILS ({len(failures)} leaves)'}")
            for group, (a, r, at) in sorted(groups.items()):
                tol = t.TOLERANCES.get(group)
                shown = "exact" if tol is None else f"rel {tol.rel:g} abs {tol.abs:g}"
                print(f"    {group:34s} abs {a:9.2e} rel {r:9.2e}  ({at}; tolerance {shown})")
            for line in failures[:10]:
                print(f"    beyond: {line}")
    return 1 if worst else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", nargs="?", type=Path, help="folder to write NAME.json into (recording)")
    parser.add_argument("--force", action="store_true", help="replace summaries that exist in OUT")
    parser.add_argument("--only", action="append", metavar="NAME", help="record only this run (repeatable)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="an extra override")
    parser.add_argument("--diff", nargs="+", type=Path, metavar="DIR", help="compare DIRs with the goldens")
    args = parser.parse_args()
    if args.diff:
        if args.out is not None:
            parser.error("--diff takes folders of its own, not OUT")
        return diff(args.diff)
    if args.out is None:
        parser.error("give OUT, the folder to record into, or --diff DIR ...")
    runs = list(_test_module().RUNS)
    unknown = sorted(set(args.only or []) - set(runs))
    if unknown:
        parser.error(f"--only: no run {', '.join(unknown)} (the runs: {', '.join(runs)})")
    return record(args.out, args.only or runs, args.set, args.force)


if __name__ == "__main__":
    sys.exit(main())
