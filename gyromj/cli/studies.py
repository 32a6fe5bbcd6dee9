"""The studies: ``gyromj tune`` and ``sweep``, and the entry into ``bench``, ``calibrate``, ``accuracy`` and
``reproduce`` (each study adds its own arguments and runs them)."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from gyromj.cli.common import Parser, StopSignal, load_scenario, output_file, scenario_overrides


def _seconds(value: float | None) -> str:
    return (
        "not measured (not settled within the run, or no initial displacement)" if value is None else f"{value:.3f} s"
    )


def cmd_tune(args: argparse.Namespace) -> int:
    import numpy as np

    from gyromj.tuning import GROUPS, tune, write_weights

    s = load_scenario(args)
    if s.control.mode not in ("correction", "both"):
        raise ValueError(f"scenario {s.name!r} has control.mode {s.control.mode!r}; tuning needs the LQR")
    try:
        seeds = tuple(int(x) for x in args.seeds.split(","))
    except ValueError:
        raise ValueError(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
    from gyromj.scenario import SEED_MAX

    if any(not 0 <= seed < SEED_MAX for seed in seeds):  # the scenario's rule; the one after the last is held out
        raise ValueError(f"--seeds must be integers from 0 to {SEED_MAX - 1}, got {args.seeds!r}")
    if args.evaluations < 1:
        raise ValueError(f"--evaluations must be >= 1, got {args.evaluations}")
    out = output_file(args.out or f"{s.name}.weights.toml", "--out", args, (".toml",))
    s = s.model_copy(update={"sim": s.sim.model_copy(update={"progress": False})})
    from gyromj.executor import make_executor

    executor = make_executor(args.workers if args.workers is not None else min(len(seeds) + 1, os.cpu_count() or 1),
                             args.cluster)  # fmt: skip
    print(f"tuning {s.name} on seeds {list(seeds)}, at most {args.evaluations} evaluations of {s.duration:g} s, "
          f"on {executor.describe()}")  # fmt: skip
    try:
        result = tune(s, seeds=seeds, max_evaluations=args.evaluations, executor=executor)
    finally:
        executor.close()
    print(
        f"initial weights: cost {result.initial.cost:.6g} (ITAE {result.initial.itae:.6g} rad s^2), "
        f"settling {_seconds(result.initial.settling_time_s)}"
    )
    print(
        f"final weights:   cost {result.final.cost:.6g} (ITAE {result.final.itae:.6g} rad s^2), "
        f"settling {_seconds(result.final.settling_time_s)}"
    )
    print(
        f"unseen seed {result.holdout_seed}: initial {result.holdout_initial.cost:.6g}, "
        f"final {result.holdout_final.cost:.6g}"
    )
    print("group exponents: " + ", ".join(f"{g} {p:+.3f}" for g, p in zip(GROUPS, result.exponents)))
    print("q = " + np.array2string(np.diag(result.q), precision=4, max_line_width=200))
    print("r = " + np.array2string(np.diag(result.r), precision=4, max_line_width=200))
    write_weights(result, out, s, force=args.force)
    print(f"written to {out} (use it with --set control.weights={out})")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from gyromj.executor import make_executor
    from gyromj.sweep import RESULTS, check_sweep_folder, parse_grid, plan, sweep

    grid = parse_grid(args.grid or [])
    if not grid:
        raise ValueError("--grid: at least one KEY=V1,V2,... is needed")
    overrides = scenario_overrides(args)
    runs = plan(args.scenario, grid, args.seeds, overrides)
    out = check_sweep_folder(Path(args.out), runs)
    executor = make_executor(args.workers, args.cluster)
    print(f"sweep of {runs[0].scenario.name}: {len(runs)} runs on {executor.describe()}, results in {out / RESULTS}")
    with StopSignal() as stop:
        counts = sweep(runs, list(grid), out, executor, logs=args.logs, stop=stop)
    if counts["interrupted"]:
        name = signal.Signals(stop.received).name
        print(f"gyromj sweep: interrupted by {name}; the {counts['ran']} finished runs are recorded, "
              "the same command resumes", file=sys.stderr)  # fmt: skip
        return 128 + stop.received
    executor.close()
    print(f"  {counts['ran']} ran ({counts['failed']} failed), {counts['skipped']} already done: {out / RESULTS}")
    return 0


def _study_arguments(name: str, study, argv: list[str]) -> argparse.Namespace:
    """A study's own arguments (its ``add_arguments``, its docstring as the --help), parsed as gyromj's."""
    parser = Parser(prog=f"gyromj {name}", description=study.__doc__)  # (its formatter shows the defaults)
    study.add_arguments(parser)
    return parser.parse_args(argv)


def cmd_bench(argv: list[str]) -> int:
    from gyromj import bench

    return bench.run(_study_arguments("bench", bench, argv))


def cmd_calibrate(argv: list[str]) -> int:
    from gyromj import calibrate

    return calibrate.run(_study_arguments("calibrate", calibrate, argv), argv)


def cmd_accuracy(argv: list[str]) -> int:
    from gyromj import accuracy

    return accuracy.run(_study_arguments("accuracy", accuracy, argv))


def cmd_reproduce(argv: list[str]) -> int:
    from gyromj import reproduce

    return reproduce.run(_study_arguments("reproduce", reproduce, argv))


# the studies with parsers of their own (heavy modules: imported when one runs), by command
OWN_PARSERS = {"bench": cmd_bench, "calibrate": cmd_calibrate, "accuracy": cmd_accuracy, "reproduce": cmd_reproduce}
