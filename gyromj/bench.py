"""``gyromj bench`` (also ``scripts/bench.py``): the project's run loop against the bare engine.

Measured side by side in one process, the cases alternating, best of ``--repeats`` (a shared machine):

* the bare engine stepping the compiled scene, ``mj_step(m, d, nstep=...)`` with no Python per step:
  the ceiling of this approach;
* the closed-loop run (road, salvo, programmed control + LQR, statistics, divergence checks) without
  logging, and with MCAP logging;

each as steps/s, real-time factor and ratio to the bare engine; the time to linearise and to design the
LQR; the process's peak memory. ``--sweep-runs N`` adds the sweep throughput (runs per minute) of N
runs on 1 and on 2 local workers, beside the machine's own ceiling: the bare engine's throughput on 2
processes over 1. ``--long S`` compares the peak memory of a logged run of S simulated
seconds with one of 20 s (each in its own process). ``--breakdown`` adds where a logged control period's
time goes: each run component (controller, road, salvo, statistics, peaks, the log's hand-off), the
divergence check, the loop itself, and the engine, in runs of its own (timed hooks), after the table;
and the engine alone on the run's trajectory against the bare engine at rest (best against best, the
breakdown's runs alternating with more of the bare engine's): the ceiling of any loop that steps this
scene.
``--user-run S`` times the run as a user starts it, ``gyromj run SCENARIO --duration S`` in a fresh process
(its companions and log writers included), against the bare engine at the timestep of 1e-4 s (the
default before ``gyromj accuracy`` chose one) over the same simulated time.
The logged case reports its log's size per simulated second.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco

from gyromj.names import DEFAULT_SCENARIO
from gyromj.scenario import Scenario, load


def bare(s: Scenario) -> float:
    from gyromj.model import build

    scene = build(s)
    m, d = scene.model, scene.make_data()
    steps = round(s.duration / s.sim.timestep)
    start = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    return time.perf_counter() - start


def loop(s: Scenario, log_path: Path | None, log_class=None) -> tuple[float, object]:
    """Wall time of one closed-loop run (logged to log_path when given) and its log."""
    from gyromj.mcaplog import LogOptions, McapLog
    from gyromj.model import build
    from gyromj.study import run

    scene = build(s)
    log = (log_class or McapLog)(scene, LogOptions(log_path, force=True)) if log_path else None
    start = time.perf_counter()
    with log or contextlib.nullcontext():  # the log's lifecycle: closed and published as the run ends
        run(s, scene=scene, observers=[log] if log else [])
    return time.perf_counter() - start, log


class _Timed:
    """A run component whose per-period hooks are timed (perf_counter around each call, the wrapper's
    own ~0.2 us included)."""

    def __init__(self, component: object):
        self.name = type(component).__name__
        self.seconds, self.calls = 0.0, 0
        for hook in ("start", "summary", "end"):
            if callable(getattr(component, hook, None)):
                setattr(self, hook, getattr(component, hook))
        for hook in ("before_step", "after_step"):
            call = getattr(component, hook, None)
            if callable(call):
                setattr(self, hook, _timed(call, self))


class _Clock:
    """Seconds and calls of one timed function."""

    def __init__(self, name: str = ""):
        self.name, self.seconds, self.calls = name, 0.0, 0


def _timed(call, clock):
    """call, adding its time and calls to clock (perf_counter around it, about 0.2 us of its own)."""
    now = time.perf_counter

    def timed(*args, **kwargs):
        start = now()
        result = call(*args, **kwargs)
        clock.seconds += now() - start
        clock.calls += 1
        return result

    return timed


def breakdown(s: Scenario, log_path: Path | None) -> dict[str, float]:
    """Where a logged control period's time goes, in us per period: each component's hooks (its Python
    and the MuJoCo calls it makes), the engine's forward pass and steps, the divergence check, and the
    loop itself (the hooks' dispatch, the stop poll: the remainder of the wall time)."""
    from gyromj.assembly import assemble
    from gyromj.mcaplog import LogOptions, McapLog
    from gyromj.model import build
    from gyromj.simulate import loop as run_loop
    from gyromj.simulate import new_fatal_warning

    scene = build(s)
    log = McapLog(scene, LogOptions(log_path, force=True)) if log_path else None
    components = [_Timed(c) for c in assemble(scene, observers=[log] if log else [])]
    forward, step, check = _Clock(), _Clock(), _Clock()
    # (the loop itself, not gyromj.study.run_scenario: each component and engine call is timed here)
    with log or contextlib.nullcontext():
        summary = run_loop(
            scene,
            scene.make_data(),
            components,
            s.duration,
            forward=_timed(mujoco.mj_forward, forward),
            step=_timed(mujoco.mj_step, step),
            check=_timed(new_fatal_warning, check),
        )
    us = 1e6 / forward.calls  # one forward pass a control period
    out: dict[str, float] = {}
    for c in components:
        out[c.name] = out.get(c.name, 0.0) + c.seconds * us
    out["divergence check"] = check.seconds * us
    engine = (forward.seconds + step.seconds) * us
    out["the loop itself"] = summary.wall_time_s * us - engine - sum(out.values())
    out["Python in all (the above)"] = sum(out.values())
    out["engine: mj_forward"] = forward.seconds * us
    out["engine: mj_step"] = step.seconds * us
    out["control period in all"] = summary.wall_time_s * us
    return out


def user_run(scenario: str, duration: float, overrides: list[str], folder: Path) -> float:
    """Wall time of ``gyromj run SCENARIO --duration D`` as a user starts it (a fresh process: imports,
    scene, its companions and log writers, the logs written beside each other), seen from outside."""
    import os

    from gyromj.supervise import bound_to_parent

    out = folder / "user.mcap"
    command = [sys.executable, "-m", "gyromj", "run", scenario, "--duration", repr(duration), "--out", str(out),
               "--force", "--set", "sim.progress=false", *[a for o in overrides for a in ("--set", o)]]  # fmt: skip
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                   preexec_fn=bound_to_parent())  # fmt: skip
    return time.perf_counter() - start


def sweep_throughput(scenario: str, runs: int, workers: int, duration: float) -> float:
    """Runs per minute of a sweep of ``runs`` seeds on ``workers`` local processes (start-up included)."""
    from gyromj.executor import make_executor
    from gyromj.sweep import plan, sweep

    batch = plan(scenario, {"vehicle.speed": ["10.0"]}, runs, [f"duration={duration!r}"])
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        executor = make_executor(workers)
        sweep(batch, ["vehicle.speed"], Path(tmp), executor, logs=False, show=False)
        executor.close()
        return 60.0 * runs / (time.perf_counter() - start)


def _bare_in_worker(scenario: str, duration: float) -> float:
    return bare(load(scenario, [f"duration={duration!r}"]))


def parallel_ceiling(scenario: str, duration: float) -> float:
    """The machine's own scaling: the bare engine's throughput on 2 processes over 1 (same work)."""
    from gyromj.executor import make_executor

    one = make_executor(1)
    one.submit(_bare_in_worker, scenario, 0.1).result()  # start-up
    alone = sum(one.submit(_bare_in_worker, scenario, duration).result() for _ in range(2))
    one.close()
    two = make_executor(2)
    for f in [two.submit(_bare_in_worker, scenario, 0.1) for _ in range(2)]:
        f.result()
    start = time.perf_counter()
    for f in [two.submit(_bare_in_worker, scenario, duration) for _ in range(2)]:
        f.result()
    together = time.perf_counter() - start
    two.close()
    return alone / together


def peak_memory_mb(scenario: str, duration: float) -> float:
    """Peak RSS [MB] of a logged ``gyromj run`` of that many simulated seconds, in its own process (the
    program as a user starts it, ``python -m gyromj``; its peak from the kernel's account of it)."""
    import os

    from gyromj.supervise import bound_to_parent

    with tempfile.TemporaryDirectory() as tmp, (Path(tmp) / "output.txt").open("w+") as output:
        command = [sys.executable, "-m", "gyromj", "run", scenario, "--duration", repr(duration),
                   "--out", str(Path(tmp) / "r.mcap"), "--set", "sim.progress=false", "--set", "study.seeds=1",
                   "--set", "study.control_off_baseline=false"]  # fmt: skip
        bound = bound_to_parent()
        child = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT, cwd=tmp, preexec_fn=bound)
        _, status, usage = os.wait4(child.pid, 0)  # this child's own resource use, not every child's so far
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode:
            output.seek(0)
            raise subprocess.CalledProcessError(child.returncode, command, output.read())
        return usage.ru_maxrss / 1024


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``gyromj bench``'s options: the command line parses them, then calls :func:`run`."""
    parser.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO)
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per timed run")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs of each case; the best counts")
    parser.add_argument("--sweep-runs", type=int, default=0, metavar="N", help="also time a sweep of N runs")
    parser.add_argument("--long", type=float, default=0.0, metavar="S", help="also compare peak memory: S s vs 20 s")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    parser.add_argument("--breakdown", action="store_true",
                        help="also time each run component per control period (logged, best of --repeats)")  # fmt: skip
    parser.add_argument("--user-run", type=float, default=0.0, metavar="S",
                        help="also time `gyromj run SCENARIO --duration S` (companions, logs) against the bare "
                             "engine at 1e-4 s over S")  # fmt: skip
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    parser.add_argument("--force", action="store_true", help="replace an existing --json file")


def run(args: argparse.Namespace) -> int:
    """``gyromj bench``: the cases timed on the parsed arguments, the table printed (0, or ValueError)."""
    from gyromj.controllers.feedback import load_weights
    from gyromj.controllers.linearize import controlled_subsystem
    from gyromj.controllers.lqr import design
    from gyromj.model import build
    from gyromj.outputs import check_file
    from gyromj.study import companions

    for flag, value, low in (("--repeats", args.repeats, 1), ("--sweep-runs", args.sweep_runs, 0)):
        if value < low:
            raise ValueError(f"{flag} must be >= {low}, got {value}")
    if not (args.duration > 0 and args.duration != float("inf")):
        raise ValueError(f"--duration must be a finite number of simulated seconds > 0, got {args.duration}")
    for flag, value in (("--long", args.long), ("--user-run", args.user_run)):
        if not value >= 0 or value == float("inf"):
            raise ValueError(f"{flag} must be a finite number of seconds >= 0, got {value}")
    if args.json is not None:
        check_file(args.json, "--json", args.force)
    s = load(args.scenario, [*args.set, f"duration={args.duration!r}", "sim.progress=false"])
    if s.duration < 10 * s.sim.ctrl_dt:  # a speed is steps over time: a handful of periods measures the clock
        raise ValueError(f"--duration must be at least ten control periods ({10 * s.sim.ctrl_dt:g} s) to time "
                         f"anything, got {args.duration:g}")  # fmt: skip
    steps = round(s.duration / s.sim.timestep)
    cases = {"bare engine": [], "closed loop, no logging": [], "closed loop, logged": []}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.mcap"
        loop(s, out)  # warm-up (imports, first compile)
        for _ in range(args.repeats):
            cases["bare engine"].append(bare(s))
            cases["closed loop, no logging"].append(loop(s, None)[0])
            cases["closed loop, logged"].append(loop(s, out)[0])
        log_mb_per_s = out.stat().st_size / 1e6 / s.duration
    scene = build(s)
    start = time.perf_counter()
    lin = controlled_subsystem(scene)
    t_lin = time.perf_counter() - start
    q, r, _ = load_weights(scene)
    start = time.perf_counter()
    design(lin.A, lin.B, q, r, s.sim.ctrl_dt, s.control.design)
    t_lqr = time.perf_counter() - start
    best = {case: min(times) for case, times in cases.items()}
    figures: dict = {"scenario": s.name, "duration_s": s.duration, "steps": steps, "repeats": args.repeats}
    print(
        f"scenario {s.name}: {s.duration:g} s simulated = {steps} steps of {s.sim.timestep:g} s, best of {args.repeats}"
    )
    print(f"{'case':<26} {'wall s':>8} {'steps/s':>10} {'x real time':>12} {'ratio to bare':>14}")
    for case, wall in best.items():
        ratio = best["bare engine"] / wall
        figures[case] = {
            "wall_s": wall,
            "steps_per_s": steps / wall,
            "realtime_factor": s.duration / wall,
            "ratio_to_bare": ratio,
        }
        print(f"{case:<26} {wall:8.3f} {steps / wall:10.0f} {s.duration / wall:12.2f} {ratio:14.3f}")
    overhead = best["closed loop, logged"] / best["closed loop, no logging"] - 1
    figures.update(logging_overhead=overhead, linearise_s=t_lin, lqr_design_s=t_lqr)
    figures["log_mb_per_simulated_s"] = log_mb_per_s
    print(f"logging overhead (best to best): {100 * overhead:+.1f} %; the log: {log_mb_per_s:.3f} MB per simulated s "
          "(its fixed part, metadata and scene, counts more in a short run)")  # fmt: skip
    print(f"linearise (controlled subsystem): {1e3 * t_lin:.1f} ms; LQR design: {1e3 * t_lqr:.1f} ms")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    figures["peak_memory_mb"] = peak
    print(f"peak memory of this process: {peak:.0f} MB")
    if args.breakdown:
        with tempfile.TemporaryDirectory() as tmp:  # alternating with bare engine runs (this VM's speed wanders)
            runs = [(bare(s), breakdown(s, Path(tmp) / "breakdown.mcap")) for _ in range(args.repeats)]
        best = min((r[1] for r in runs), key=lambda r: r["control period in all"])
        bare_wall = min([r[0] for r in runs] + cases["bare engine"])  # best against best, as the table
        figures["breakdown_us_per_control_period"] = best
        print(f"where a control period goes (logged, its own {args.repeats} run(s) with timed hooks, the best), "
              "us per period:")  # fmt: skip
        for name, value in best.items():
            print(f"  {name:<40} {value:8.1f}")
        engine = best["engine: mj_forward"] + best["engine: mj_step"]
        share = engine / best["control period in all"]
        figures["engine_share_of_control_period"] = share
        print(f"  the engine's share of the period (on the run's own trajectory): {100 * share:.1f} %")
        # the bare engine steps the scene at rest; the same steps on the run's trajectory cost more (the
        # constraint solver iterates, the forward pass a period is extra): the ceiling of any loop of ours
        bare_us = 1e6 * bare_wall / (steps / s.steps_per_control)
        ceiling = bare_us / engine
        figures["engine_on_trajectory_ratio_to_bare"] = ceiling
        print(f"  the engine alone on the run's trajectory runs at {ceiling:.3f}x the bare engine (best against "
              "best: the most a loop could reach with no Python at all)")  # fmt: skip
    if args.user_run:
        user_s = load(args.scenario, [*args.set, f"duration={args.user_run!r}"])
        old_step = load(args.scenario, [*args.set, f"duration={args.user_run!r}", "sim.timestep=1e-4"])
        times: dict[str, list[float]] = {"user": [], "bare": []}
        with tempfile.TemporaryDirectory() as tmp:
            for _ in range(args.repeats):  # alternating
                times["user"].append(user_run(args.scenario, args.user_run, args.set, Path(tmp)))
                times["bare"].append(bare(old_step))
        user, bare_old = min(times["user"]), min(times["bare"])
        figures["user_run"] = {
            "simulated_s": args.user_run,
            "timestep_s": user_s.sim.timestep,
            "companions": list(companions(user_s)),
            "wall_s": user,
            "bare_engine_1e-4_wall_s": bare_old,
            "speed_ratio": bare_old / user,
        }
        print(f"`gyromj run {args.scenario} --duration {args.user_run:g}` as a user starts it (h = "
              f"{user_s.sim.timestep:.4g} s; companions: {', '.join(companions(user_s)) or 'none'}; logged): "
              f"{user:.2f} s; the bare engine at h = 1e-4 s over the same time: {bare_old:.2f} s; "
              f"speed ratio {bare_old / user:.2f}")  # fmt: skip
    if args.sweep_runs:
        one = sweep_throughput(args.scenario, args.sweep_runs, 1, args.duration)
        two = sweep_throughput(args.scenario, args.sweep_runs, 2, args.duration)
        ceiling = parallel_ceiling(args.scenario, args.duration)
        figures.update(sweep_runs_per_min_1_worker=one, sweep_runs_per_min_2_workers=two, sweep_speedup=two / one,
                       bare_engine_2_process_speedup=ceiling)  # fmt: skip
        print(f"sweep of {args.sweep_runs} runs of {args.duration:g} s: {one:.2f} runs/min on 1 worker, "
              f"{two:.2f} on 2 ({two / one:.2f}x); this machine's ceiling, the bare engine on 2 processes "
              f"over 1: {ceiling:.2f}x")  # fmt: skip
    if args.long:
        short, long = peak_memory_mb(args.scenario, 20.0), peak_memory_mb(args.scenario, args.long)
        figures.update(peak_memory_20s_mb=short, peak_memory_long_mb=long, long_s=args.long)
        change = 100 * (long / short - 1)
        print(f"peak memory of a logged run: 20 s {short:.0f} MB, {args.long:g} s {long:.0f} MB ({change:+.1f} %)")
    if args.json is not None:
        from gyromj.outputs import write_text

        write_text(Path(args.json), json.dumps(figures, indent=2) + "\n", args.force)
    return 0
