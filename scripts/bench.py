"""The project's run loop against the bare engine, side by side in one process.

    .venv/bin/python scripts/bench.py [--scenario bump] [--duration 3] [--repeats 5]

Prints steps/s, real-time factor and the ratio to the bare engine for: the bare engine stepping the
compiled scene (``mj_step(m, d, nstep=...)``, no Python per step: the ceiling of this approach); the
closed-loop run (road, controller, divergence checks) without logging; the same with MCAP logging. Also
the time to linearise and to design the LQR, and the process's peak memory. Best of the repeats for
each (a shared machine), the cases alternating.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import mujoco

import gyromj
from gyromj.controllers.feedback import load_weights
from gyromj.controllers.linearize import controlled_subsystem
from gyromj.controllers.lqr import design
from gyromj.mcaplog import McapLog
from gyromj.model import build


def bare(s: gyromj.Scenario) -> float:
    scene = build(s)
    m, d = scene.model, scene.make_data()
    steps = round(s.duration / s.sim.timestep)
    start = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    return time.perf_counter() - start


def loop(s: gyromj.Scenario, log_path: Path | None, log_class: type[McapLog] = McapLog) -> tuple[float, McapLog | None]:
    """Wall time of one closed-loop run (logged to log_path when given) and its log."""
    scene = build(s)
    log = log_class(scene, log_path, scenario_source="", force=True) if log_path else None
    start = time.perf_counter()
    gyromj.run(s, scene=scene, observers=[log] if log else [])
    if log:
        log.close()
    return time.perf_counter() - start, log


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="bump")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    s = gyromj.load_scenario(args.scenario, [f"duration={args.duration!r}", "sim.progress=false"])
    steps = round(s.duration / s.sim.timestep)
    times = {"bare engine": [], "closed loop, no logging": [], "closed loop, logged": []}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        loop(s, out)  # warm-up (imports, first compile)
        for _ in range(args.repeats):
            times["bare engine"].append(bare(s))
            times["closed loop, no logging"].append(loop(s, None)[0])
            times["closed loop, logged"].append(loop(s, out)[0])
    scene = build(s)
    start = time.perf_counter()
    lin = controlled_subsystem(scene)
    t_lin = time.perf_counter() - start
    q, r, _ = load_weights(scene)
    start = time.perf_counter()
    design(lin.A, lin.B, q, r, s.sim.ctrl_dt, s.control.design)
    t_lqr = time.perf_counter() - start
    best_bare = min(times["bare engine"])
    print(
        f"scenario {s.name}: {s.duration:g} s simulated = {steps} steps of {s.sim.timestep:g} s, best of {args.repeats}"
    )
    print(f"{'case':<26} {'wall s':>8} {'steps/s':>10} {'x real time':>12} {'ratio to bare':>14}")
    for case, runs in times.items():
        best = min(runs)
        print(f"{case:<26} {best:8.3f} {steps / best:10.0f} {s.duration / best:12.2f} {best_bare / best:14.3f}")
    print(f"linearise (controlled subsystem): {1e3 * t_lin:.1f} ms; LQR design: {1e3 * t_lqr:.1f} ms")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory of this process: {peak:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
