"""Wall time of a run with and without MCAP logging, side by side in one process.

    .venv/bin/python scripts/bench_logging.py [--scenario bump] [--duration 3] [--pairs 9]

Runs the two cases in adjacent pairs (logged, bare), so that the load of a shared machine hits both
alike, and prints: the best and median wall time of each; the median of the pairs' ratios; and where
the logging work goes: the observer's share of the simulation thread (copying raw values) and the CPU
time of the writer process (encoding, compression, writing), which runs beside the simulation.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import gyromj
from gyromj.mcaplog import McapLog

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gyromj.bench import loop  # noqa: E402


class TimedLog(McapLog):
    """McapLog that also counts its own cost on the simulation thread and in its writer process."""

    observer_s = 0.0
    writer_cpu_s = 0.0

    def before_step(self, d):
        start = time.perf_counter()
        super().before_step(d)
        self.observer_s += time.perf_counter() - start

    def close(self, summary=None, state="complete"):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        super().close(summary, state)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)  # the writer process, now reaped
        self.writer_cpu_s = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="bump")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--pairs", type=int, default=9)
    args = parser.parse_args()
    s = gyromj.load_scenario(args.scenario, [f"duration={args.duration!r}", "sim.progress=false"])
    bare, logged, ratios, observer, writer = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        loop(s, out, TimedLog)  # warm-up
        for _ in range(args.pairs):
            wall, log = loop(s, out, TimedLog)
            logged.append(wall)
            observer.append(log.observer_s / wall)
            writer.append(log.writer_cpu_s / wall)
            bare.append(loop(s, None)[0])
            ratios.append(logged[-1] / bare[-1])
        size = out.stat().st_size
    print(f"scenario {args.scenario}, {args.duration:g} s simulated, {args.pairs} pairs")
    for label, runs in (("without logging", bare), ("with logging", logged)):
        print(
            f"  {label:<16} wall best {min(runs):.3f} s, median {statistics.median(runs):.3f} s "
            f"({args.duration / min(runs):.2f}x real time at best)"
        )
    print(f"  log file {size / 1e6:.2f} MB ({size / args.duration / 1e6:.2f} MB per simulated second)")
    print(
        f"  logging overhead: median of pair ratios {100 * (statistics.median(ratios) - 1):+.1f} %, "
        f"best to best {100 * (min(logged) / min(bare) - 1):+.1f} %"
    )
    print(
        f"  where it goes: observer {100 * statistics.median(observer):.1f} % of the simulation thread; "
        f"writer process {100 * statistics.median(writer):.1f} % of one core"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
