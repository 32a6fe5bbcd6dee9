"""The ``gyromj`` command line.

Exit status: 0 success, 2 bad input (one line naming the field, the rule and the value), 3 the physics
diverged (the message names MuJoCo's warning and the simulated time).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3


def _scenario_overrides(args: argparse.Namespace) -> list[str]:
    overrides = list(args.set or [])
    if getattr(args, "duration", None) is not None:
        overrides.append(f"duration={args.duration!r}")
    if getattr(args, "seed", None) is not None:
        overrides.append(f"seed={args.seed!r}")
    return overrides


def _print_summary(summary: dict) -> None:
    print(f"scenario {summary['scenario']} (seed {summary['seed']})")
    print(
        f"  simulated {summary['sim_time_s']:.3f} s in {summary['wall_time_s']:.2f} s of wall time "
        f"({summary['realtime_factor']:.2f}x real time, {summary['physics_steps']} steps)"
    )
    angles = summary["peak_angle_rad"]
    print("  peak angles [mrad]: " + ", ".join(f"{k} {1e3 * v:.3g}" for k, v in angles.items()))
    torques = summary["peak_torque_nm"]
    print("  peak torques [N m]: " + ", ".join(f"{k} {v:.3g}" for k, v in torques.items()))


def _check_writable(path: str, flag: str) -> Path:
    out = Path(path)
    if not out.parent.exists():
        raise ValueError(f"{flag} {path}: the folder {str(out.parent)!r} does not exist")
    if out.is_dir():
        raise ValueError(f"{flag} {path}: is a folder, not a file")
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from gyromj import scenario as scenarios
    from gyromj.simulate import run

    if args.out is not None:
        print(
            "gyromj run: --out is not available yet: MCAP logging arrives with its own issue; "
            "use --summary-json for the figures",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    s = scenarios.load(args.scenario, _scenario_overrides(args))
    summary_path = _check_writable(args.summary_json, "--summary-json") if args.summary_json else None
    result = run(s)
    _print_summary(result.summary)
    if summary_path is not None:
        summary_path.write_text(json.dumps(result.summary, indent=2, sort_keys=True) + "\n")
        print(f"  summary written to {summary_path}")
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    from gyromj.scenario import DEFAULT_SCENARIO, bundled_scenarios

    for b in bundled_scenarios():
        mark = " (default)" if b.name == DEFAULT_SCENARIO else ""
        print(f"{b.name:<22} {b.description}{mark}")
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from gyromj import scenario as scenarios
    from gyromj.scenario import Scenario

    s = scenarios.load(args.scenario, _scenario_overrides(args))
    for key, value in s.flat().items():
        section, _, name = key.rpartition(".")
        model = Scenario
        for part in section.split(".") if section else ():
            model = model.model_fields[part].annotation
        info = model.model_fields[name]
        unit = (info.json_schema_extra or {}).get("unit", "-")
        print(f"{key:<40} {value!s:<28} {unit:<10} {info.description or ''}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from gyromj import scenario as scenarios
    from gyromj.model import build

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("gyromj view: no display (DISPLAY is not set); use `gyromj run` for headless runs", file=sys.stderr)
        return EXIT_BAD_INPUT
    import mujoco.viewer

    s = scenarios.load(args.scenario, _scenario_overrides(args))
    scene = build(s)
    mujoco.viewer.launch(scene.model, scene.make_data())
    return 0


def make_parser() -> argparse.ArgumentParser:
    from gyromj.scenario import DEFAULT_SCENARIO

    parser = argparse.ArgumentParser(
        prog="gyromj",
        description="Gyro-stabilised platform on the elastic launcher of a self-propelled AA missile system (MuJoCo).",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def scenario_args(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "scenario",
            nargs="?",
            default=DEFAULT_SCENARIO,
            help=f"bundled scenario name or path of a .toml file (default: {DEFAULT_SCENARIO})",
        )
        p.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a parameter by its dotted key, e.g. --set pedestal.mass=450 (repeatable)",
        )

    p = sub.add_parser("run", help="run a scenario headless and print its summary")
    scenario_args(p)
    p.add_argument("--out", metavar="FILE.mcap", help="MCAP log of the run")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (overrides the scenario)")
    p.add_argument("--seed", type=int, metavar="N", help="seed (overrides the scenario)")
    p.add_argument("--summary-json", metavar="FILE", help="write the summary figures to FILE as JSON")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenarios", help="list the bundled scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("params", help="print the resolved parameter set with units and sources")
    scenario_args(p)
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("view", help="open MuJoCo's interactive viewer (needs a display)")
    scenario_args(p)
    p.set_defaults(func=cmd_view)
    return parser


def main(argv: list[str] | None = None) -> int:
    from gyromj.scenario import ConfigError
    from gyromj.simulate import PhysicsError

    args = make_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ValueError) as exc:
        print(f"gyromj {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except PhysicsError as exc:
        print(f"gyromj {args.command}: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except BrokenPipeError:  # output piped into `head` and the like
        return 0


if __name__ == "__main__":
    sys.exit(main())
