"""Wall time of a run with and without MCAP logging, side by side in one process.

    .venv/bin/python scripts/bench_logging.py [--scenario bump] [--duration 3] [--repeats 3]

Alternates the two cases (so that load on a shared machine hits both alike) and prints, for each,
the best and the median wall time, and the logging overhead at the default rates (signals at the
control rate, transforms at 50 Hz) from the best times: on a shared virtual machine the spread between
identical runs reaches 30 %, and the best of several runs is the stable estimate of the work done.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import gyromj
from gyromj.mcaplog import McapLog
from gyromj.model import build


def timed_run(s: gyromj.Scenario, log_path: Path | None) -> tuple[float, float]:
    """(wall, CPU) seconds of one run; CPU time counts this process's threads only."""
    scene = build(s)
    log = McapLog(scene, log_path, scenario_source="", force=True) if log_path else None
    start, cpu = time.perf_counter(), time.process_time()
    gyromj.run(s, scene=scene, observers=[log] if log else [])
    if log:
        log.close()
    return time.perf_counter() - start, time.process_time() - cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="bump")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    s = gyromj.load_scenario(args.scenario, [f"duration={args.duration!r}", "sim.progress=false"])
    bare, logged = [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        timed_run(s, None)  # warm-up
        for _ in range(args.repeats):
            bare.append(timed_run(s, None))
            logged.append(timed_run(s, out))
        size = out.stat().st_size
    print(f"scenario {args.scenario}, {args.duration:g} s simulated, {args.repeats} repeats each")
    for label, runs in (("without logging", bare), ("with logging", logged)):
        wall = [w for w, _ in runs]
        cpu = [c for _, c in runs]
        print(
            f"  {label:<16} wall best {min(wall):.3f} s, median {statistics.median(wall):.3f} s "
            f"({args.duration / min(wall):.2f}x real time); CPU best {min(cpu):.3f} s"
        )
    print(f"  log file {size / 1e6:.2f} MB")
    wall_ratio = min(w for w, _ in logged) / min(w for w, _ in bare)
    cpu_ratio = min(c for _, c in logged) / min(c for _, c in bare)
    print(
        f"  logging overhead (best to best): wall {100 * (wall_ratio - 1):+.1f} %, CPU {100 * (cpu_ratio - 1):+.1f} %"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
