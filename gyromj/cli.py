"""The ``gyromj`` command line.

Exit status: 0 success, 2 bad input (one line naming the field, the rule and the value), 3 the physics
diverged (the message names MuJoCo's warning and the simulated time), 4 an output could not be written
(a full or read-only disk: one line, the partial log kept as FILE.partial), 130 / 143 interrupted by
SIGINT / SIGTERM (every log closed). The module imports nothing heavy until a subcommand runs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from pathlib import Path

from gyromj.outputs import check_distinct  # standard library only: --help stays quick

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_INTERRUPTED = 128 + 2  # SIGINT
EXIT_WRITE_FAILED = 4


def _flag_overrides(args: argparse.Namespace) -> dict[str, str]:
    """The overrides that --duration and --seed make, each with how a message names it."""
    out = {}
    if getattr(args, "duration", None) is not None:
        out[f"duration={args.duration!r}"] = f"--duration {args.duration:g}"
    if getattr(args, "seed", None) is not None:
        out[f"seed={args.seed!r}"] = f"--seed {args.seed}"
    return out


def _scenario_overrides(args: argparse.Namespace) -> list[str]:
    return [*(args.set or []), *_flag_overrides(args)]


def _load(args: argparse.Namespace):
    """The scenario a subcommand names, with its --set, --duration and --seed."""
    from gyromj import scenario as scenarios

    return scenarios.load(args.scenario, _scenario_overrides(args), _flag_overrides(args))


def _check_file(path: str, flag: str, args: argparse.Namespace, suffixes: tuple[str, ...] = ()) -> Path:
    """An output file, checked before any work (gyromj.outputs' rule; --force to replace one)."""
    from gyromj.outputs import check_file

    return check_file(path, flag, getattr(args, "force", False), suffixes)


def _check_folder(path: str, flag: str, args: argparse.Namespace) -> Path:
    from gyromj.outputs import check_folder

    return check_folder(path, flag, getattr(args, "force", False))


def _write_json(path: Path, data: dict, args: argparse.Namespace) -> None:
    from gyromj.outputs import write_text

    write_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n", getattr(args, "force", False))


def _check_port(port: int, busy: bool) -> None:
    """--live's port: in range, and (busy) free now, so that a busy port fails before any log exists."""
    import socket

    if not 1024 <= port <= 65535:
        raise ValueError(f"--live-port must be in 1024..65535 (an unprivileged port), got {port}")
    if not busy:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        # as a server binds: a port a closed connection left in TIME_WAIT is free to serve on again
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as exc:
            raise ValueError(f"--live-port {port}: cannot serve on 127.0.0.1:{port} ({exc.strerror})") from None


def _every(rate_hz: float | None, ctrl_dt: float, flag: str, default: int | None) -> int | None:
    """Control periods per logged sample for a rate in Hz; the rate must divide the control rate."""
    if rate_hz is None:
        return default
    ctrl_hz = 1.0 / ctrl_dt
    if not rate_hz > 0 or rate_hz > ctrl_hz * (1 + 1e-9):
        raise ValueError(f"{flag} must be > 0 and at most the control rate {ctrl_hz:g} Hz, got {rate_hz:g}")
    n = ctrl_hz / rate_hz
    if abs(n - round(n)) > 1e-6 * n:
        whole = [f"{ctrl_hz / k:g}" for k in range(1, int(ctrl_hz) + 1) if abs(ctrl_hz / k - round(ctrl_hz / k)) < 1e-9]
        raise ValueError(
            f"{flag} must be the control rate {ctrl_hz:g} Hz divided by a whole number "
            f"({', '.join(whole[:12])} ... Hz), got {rate_hz:g}"
        )
    return round(n)


class _StopSignal:
    """Turns SIGINT / SIGTERM into a polite stop of the run loop (the log is then closed properly)."""

    def __init__(self):
        self.received: int | None = None
        self.previous = {}

    def __enter__(self) -> _StopSignal:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        self.received = signum

    def __call__(self) -> bool:
        return self.received is not None

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)


def cmd_run(args: argparse.Namespace) -> int:
    from gyromj import scenario as scenarios
    from gyromj.console import log_lines, summary_lines
    from gyromj.errors import Interrupted, PhysicsError
    from gyromj.mcaplog import LogOptions
    from gyromj.outputs import default_log_path
    from gyromj.study import run_study

    s = _load(args)
    summary_path = _check_file(args.summary_json, "--summary-json", args) if args.summary_json is not None else None
    signal_every = _every(args.signal_rate, s.sim.ctrl_dt, "--signal-rate", None)
    tf_every = _every(args.tf_rate, s.sim.ctrl_dt, "--tf-rate", None)
    if args.no_log and (args.out or args.live or args.companion_logs):
        raise ValueError("--no-log cannot be combined with --out, --live or --companion-logs")
    record_path = None
    if args.record_pedestal is not None:
        record_path = _check_file(args.record_pedestal, "--record-pedestal", args, (".npz",))
    _check_port(args.live_port, busy=args.live)
    if args.magnify is not None and not (math.isfinite(args.magnify) and 1.0 <= args.magnify <= 1e4):
        raise ValueError(f"--magnify must be a number from 1 to 10000, got {args.magnify:g}")
    log = None
    if not args.no_log:
        source = scenarios.resolve_path(args.scenario).read_text()
        if args.set or args.duration is not None or args.seed is not None:
            source += "\n# command-line overrides\n" + "".join(f"# --set {o}\n" for o in _scenario_overrides(args))
        out = _check_file(args.out, "--out", args, (".mcap",)) if args.out is not None else default_log_path(s.name)
        # --magnify unset: LogOptions' default, gyromj.foxscene.DEFAULT_MAGNIFICATION
        magnify = {"magnification": args.magnify} if args.magnify is not None else {}
        log = LogOptions(out, source, signal_every, tf_every, args.force, args.live, args.live_port,
                         companions=args.companion_logs, **magnify)  # fmt: skip
    from gyromj.study import companion_logs, companions

    if args.companion_logs and not companions(s):
        print(f"  --companion-logs: {s.name} has no companion runs (study.seeds, study.control_off_baseline)",
              file=sys.stderr)  # fmt: skip

    outputs = {"--out": log.path if log else None, "--summary-json": summary_path, "--record-pedestal": record_path}
    for label, path in companion_logs(s, log).items():  # beside the run's log
        outputs[f"the {label} companion's log"] = path
    check_distinct(outputs)

    def announce(text: str) -> None:
        print(f"  {text}", file=sys.stderr, flush=True)

    with _StopSignal() as stop:
        try:
            summary = run_study(s, log=log, record_pedestal=record_path, stop=stop, announce=announce)
        except Interrupted as exc:
            print(f"gyromj run: {exc} (by {signal.Signals(stop.received).name})", file=sys.stderr)
            return 128 + stop.received
        except PhysicsError:
            if log is not None:
                print(f"  log (up to the divergence) written to {log.path}", file=sys.stderr)
            raise
    for line in summary_lines(summary):
        print(line)
    if record_path is not None:
        print(f"  pedestal motion recorded to {record_path}")
    if summary_path is not None:
        _write_json(summary_path, summary.to_dict(), args)
        print(f"  summary written to {summary_path}")
    files = log_lines(summary)
    if stop.received is not None:
        name = signal.Signals(stop.received).name
        from gyromj.study import CompanionFigures

        companions = summary.part(CompanionFigures)
        logged = summary.log is not None or any(r.log is not None for r in (companions.runs if companions else ()))
        logs = ("; every log was closed and holds everything simulated up to then:" if logged
                else "; no log was written (--no-log):")  # fmt: skip
        print(f"gyromj run: interrupted by {name} at t = {summary.sim_time_s:.3f} s{logs}", file=sys.stderr)
        for line in files:
            print(line, file=sys.stderr)
        return 128 + stop.received
    for line in files:
        print(line)
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    from gyromj.scenario import DEFAULT_SCENARIO, bundled_scenarios

    for b in bundled_scenarios():
        mark = " (default)" if b.name == DEFAULT_SCENARIO else ""
        print(f"{b.name:<22} {b.description}{mark}")
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from gyromj.scenario import field_info

    s = _load(args)
    for key, value in s.flat().items():
        info = field_info(key)
        unit = (info.json_schema_extra or {}).get("unit", "-")
        print(f"{key:<40} {value!s:<28} {unit:<10} {info.description or ''}")
    return 0


def cmd_linearize(args: argparse.Namespace) -> int:
    import numpy as np

    from gyromj.controllers.feedback import load_weights
    from gyromj.controllers.linearize import controlled_subsystem
    from gyromj.controllers.lqr import describe_poles, design
    from gyromj.model import build

    s = _load(args)
    out = _check_file(args.out, "--out", args, (".npz", ".mat")) if args.out is not None else None
    bode = _check_folder(args.bode, "--bode", args) if args.bode is not None else None
    check_distinct({"--out": out, "--bode": bode})
    scene = build(s)
    lin = controlled_subsystem(scene)
    if bode is not None and lin.meta["E"].shape[1] == 0:
        raise ValueError(f"--bode {bode}: scenario {s.name!r} has a fixed base: there is no base motion to reject")
    q, r, source = load_weights(scene)
    gains = design(lin.A, lin.B, q, r, s.sim.ctrl_dt, s.control.design)
    print(f"scenario {s.name}: {lin.A.shape[0]} states, {lin.B.shape[1]} inputs, {lin.meta['E'].shape[1]} disturbances")
    print("  states:  " + ", ".join(lin.state_names))
    print("  inputs:  " + ", ".join(lin.input_names))
    print("  disturbances: " + (", ".join(lin.meta["disturbance_names"]) or "none (fixed base)"))
    print("open-loop poles (continuous):")
    print("\n".join(describe_poles(np.linalg.eigvals(lin.A))))
    print(f"closed-loop poles, {gains.design} LQR, weights {source} (continuous, A - BK):")
    print("\n".join(describe_poles(gains.poles_continuous)))
    print(f"closed-loop poles sampled at {s.sim.ctrl_dt:g} s (spectral radius {gains.spectral_radius:.6f}):")
    print("\n".join(describe_poles(gains.poles_sampled, sampled=True, ctrl_dt=s.sim.ctrl_dt)))
    if out is not None:
        arrays = {
            "A": lin.A,
            "B": lin.B,
            "E": lin.meta["E"],
            "K": gains.K,
            "Q": gains.Q,
            "R": gains.R,
            "state_names": np.array(lin.state_names),
            "input_names": np.array(lin.input_names),
            "disturbance_names": np.array(lin.meta["disturbance_names"], dtype=str),
            "paper_names": np.array(lin.meta["paper_names"]),
            "operating_qpos": lin.qpos,
            "operating_qvel": lin.qvel,
            "operating_ctrl": lin.ctrl,
            "ctrl_dt": np.array(s.sim.ctrl_dt),
            "scenario": np.array(s.name),
        }
        from gyromj.outputs import replacing

        with replacing(out, args.force) as temporary, temporary.open("wb") as f:
            if out.suffix == ".npz":
                np.savez(f, **arrays)
            else:
                from scipy.io import savemat

                savemat(f, arrays)
        print(f"written to {out}")
    if bode is not None:
        from gyromj.outputs import replacing_folder
        from gyromj.plots import plot_disturbance_rejection

        with replacing_folder(bode, args.force) as folder:
            written = plot_disturbance_rejection(lin, gains, folder)
        for path in written:
            print(bode / path.name)
    return 0


def _seconds(value: float | None) -> str:
    return (
        "not measured (not settled within the run, or no initial displacement)" if value is None else f"{value:.3f} s"
    )


def cmd_tune(args: argparse.Namespace) -> int:
    import numpy as np

    from gyromj.tuning import GROUPS, tune, write_weights

    s = _load(args)
    if s.control.mode not in ("correction", "both"):
        raise ValueError(f"gyromj tune: scenario {s.name!r} has control.mode {s.control.mode!r}; tuning needs the LQR")
    try:
        seeds = tuple(int(x) for x in args.seeds.split(","))
    except ValueError:
        raise ValueError(f"--seeds must be comma-separated integers, got {args.seeds!r}") from None
    if args.evaluations < 1:
        raise ValueError(f"--evaluations must be >= 1, got {args.evaluations}")
    out = _check_file(args.out or f"{s.name}.weights.toml", "--out", args, (".toml",))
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
        raise ValueError("gyromj sweep needs at least one --grid key=v1,v2,...")
    overrides = _scenario_overrides(args)
    runs = plan(args.scenario, grid, args.seeds, overrides)
    out = check_sweep_folder(Path(args.out), runs)
    executor = make_executor(args.workers, args.cluster)
    print(f"sweep of {runs[0].scenario.name}: {len(runs)} runs on {executor.describe()}, results in {out / RESULTS}")
    with _StopSignal() as stop:
        counts = sweep(runs, list(grid), out, executor, logs=args.logs, stop=stop)
    if counts["interrupted"]:
        name = signal.Signals(stop.received).name
        print(f"gyromj sweep: interrupted by {name}; the {counts['ran']} finished runs are recorded, "
              "the same command resumes", file=sys.stderr)  # fmt: skip
        return 128 + stop.received
    executor.close()
    print(f"  {counts['ran']} ran ({counts['failed']} failed), {counts['skipped']} already done: {out / RESULTS}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from gyromj.compare import run_compare

    try:
        amplitudes = [float(a) for a in args.amplitudes.split(",")]
    except ValueError:
        raise ValueError(f"--amplitudes must be comma-separated numbers in rad, got {args.amplitudes!r}") from None
    out = _check_folder(args.out, "--out", args)
    summary_path = _check_file(args.summary_json, "--summary-json", args) if args.summary_json is not None else None
    check_distinct({"--out": out, "--summary-json": summary_path})
    s = _load(args)
    # an initial displacement in rad (within the gimbals' stops), or a factor on the pedestal excitation
    high = 5.0 if s.excitation.kind == "pedestal" else 0.5
    if not amplitudes or any(not 0 < a <= high for a in amplitudes):
        what = "factors of the excitation" if high == 5.0 else "initial displacements in rad"
        raise ValueError(f"--amplitudes must be {what} in (0, {high:g}], got {args.amplitudes!r}")
    from gyromj.outputs import replacing_folder

    with replacing_folder(out, args.force) as folder:
        summary = run_compare(s, amplitudes, folder)
    summary["figures"] = [str(out / Path(p).name) for p in summary["figures"]]
    unit = "x" if s.excitation.kind == "pedestal" else " rad"
    print(f"scenario {s.name}: total rms difference over the angles / their rms (linear - nonlinear)")
    for key, values in summary["rms_error_rel"].items():
        shown = (f"{a}{unit}: {100 * v:.3g} %" if v is not None else f"{a}{unit}: diverged" for a, v in values.items())
        print(f"  {key:<20} " + ", ".join(shown))
    print(
        f"  linear model trusted (within 10 % rms, closed loop) up to {summary['linear_validity_amplitude_rad']}{unit}"
    )
    print(f"  paper's A, B against the engine's: {summary['paper_model_ab_max_entry_rel_diff']:.3g} (paper's "
          f"configuration), {summary['paper_model_ab_max_entry_rel_diff_real_frames']:.3g} (real frames)")  # fmt: skip
    print(f"  figures and logs in {out}")
    if summary_path is not None:
        _write_json(summary_path, summary, args)
        print(f"  summary written to {summary_path}")
    return 0


def cmd_paper_model(args: argparse.Namespace) -> int:
    from gyromj.compare_matrices import compare, paper_configuration

    out = _check_file(args.summary_json, "--summary-json", args) if args.summary_json else None
    summary: dict = {}
    for key, real in (
        ("paper_model_ab_max_entry_rel_diff", False),
        ("paper_model_ab_max_entry_rel_diff_real_frames", True),
    ):
        result = compare(paper_configuration(args.scenario, args.set or [], real_frames=real))
        what = "real gyro frames" if real else "gyro frames negligible (the paper's configuration)"
        print(f"{what}: {result['entries_compared']} non-zero scaled entries of the paper's A and B, largest "
              f"relative difference from the engine's {result['max_entry_rel_diff']:.3g}; the engine's other "
              f"entries are at most {result['engine_only_max_rel_size']:.2g} of the largest")  # fmt: skip
        for name, value in list(result["differing_entries"].items())[:12]:
            print(f"    {name}: {value:.3g}")
        summary[key] = result["max_entry_rel_diff"]
        summary[key.replace("max_entry_rel_diff", "details")] = result
    if out is not None:
        _write_json(out, summary, args)
        print(f"  summary written to {out}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from gyromj.logread import describe, scan

    info = scan(Path(args.log))
    print(describe(info))
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from gyromj.logread import scan
    from gyromj.outputs import replacing_folder
    from gyromj.plots import plot_log

    log = Path(args.log)
    out = _check_folder(args.out, "--out", args)
    scan(log)  # fails early and clearly on a file that is not MCAP
    with replacing_folder(out, args.force) as folder:
        written = plot_log(log, folder)
    for path in written:
        print(out / path.name)
    return 0


def cmd_export_mjcf(args: argparse.Namespace) -> int:
    from gyromj.model import build, scene_xml
    from gyromj.outputs import write_text

    out = _check_file(args.out, "OUT", args, (".xml",))
    s = _load(args)
    scene = build(s)
    write_text(out, scene_xml(scene), args.force)
    print(f"scene of {s.name} written to {out} (open it with: python -m mujoco.viewer --mjcf={out})")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from gyromj.model import build

    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("gyromj view: no display (DISPLAY is not set); use `gyromj run` for headless runs", file=sys.stderr)
        return EXIT_BAD_INPUT
    import mujoco.viewer

    s = _load(args)
    scene = build(s)
    mujoco.viewer.launch(scene.model, scene.make_data())
    return 0


class Parser(argparse.ArgumentParser):
    """argparse with bad options reported as one line (the rule of every gyromj error), exit 2, and
    docstring markup (``code``, :mod:`name`) shown as plain text in --help."""

    def __init__(self, *args, **kwargs):
        if kwargs.get("description"):
            kwargs["description"] = plain(kwargs["description"])
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message} (see {self.prog} --help)\n")


def plain(text: str) -> str:
    """Docstring text without its reStructuredText markup."""
    import re

    return re.sub(r":\w+:`([^`]+)`", r"\1", text).replace("``", "")


def make_parser() -> argparse.ArgumentParser:
    from gyromj.names import DEFAULT_SCENARIO

    parser = Parser(
        prog="gyromj",
        description="Gyro-stabilised platform on the elastic launcher of a self-propelled AA missile system (MuJoCo).",
    )
    parser.add_argument("--version", action="version", version=f"gyromj {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    parser.subcommands = sub.choices  # name -> its parser

    def scenario_args(p: argparse.ArgumentParser, default: str = DEFAULT_SCENARIO) -> None:
        p.add_argument(
            "scenario",
            nargs="?",
            default=default,
            help=f"bundled scenario name or path of a .toml file (default: {default})",
        )
        p.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a parameter by its dotted key, e.g. --set pedestal.mass=450 (repeatable)",
        )

    p = sub.add_parser("run", help="run a scenario headless and print its summary")
    scenario_args(p)
    p.add_argument("--out", metavar="FILE.mcap", help="MCAP log of the run (default: a new file under runs/)")
    p.add_argument("--force", action="store_true",
                   help="replace existing outputs (log, --summary-json, --record-pedestal) once complete")  # fmt: skip
    p.add_argument("--no-log", action="store_true", help="write no MCAP log (benchmarks)")
    p.add_argument("--companion-logs", action="store_true",
                   help="also log each companion run (control-off, extra seeds) beside the run's log; their "
                        "figures are in the summary without")  # fmt: skip
    p.add_argument("--live", action="store_true", help="also serve the channels to Foxglove over WebSocket")
    p.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                   help="port of --live, on 127.0.0.1 only (1024-65535, default 8765)")  # fmt: skip
    p.add_argument(
        "--signal-rate",
        type=float,
        metavar="HZ",
        help="signal logging rate (default 50 Hz, which viewers plot smoothly; 1000, the control rate, for analysis)",
    )
    p.add_argument("--tf-rate", type=float, metavar="HZ", help="transform logging rate (default: 50 Hz)")
    p.add_argument("--magnify", type=float, metavar="X",
                   help="magnification of the platform's and gimbals' deviations in the log's close-up twin "
                        "(default 100: 1 mrad shows as 0.1 rad)")  # fmt: skip
    p.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (overrides the scenario)")
    p.add_argument("--seed", type=int, metavar="N", help="seed (overrides the scenario)")
    p.add_argument("--summary-json", metavar="FILE", help="write the summary figures to FILE as JSON")
    p.add_argument(
        "--record-pedestal", metavar="FILE.npz", help="record the pedestal's inertial motion (for excitation.source)"
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenarios", help="list the bundled scenarios")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("params", help="print the resolved parameter set with units and sources")
    scenario_args(p)
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("linearize", help="the engine's linear model of the gyro platform, its LQR and poles")
    scenario_args(p)
    p.add_argument("--out", metavar="FILE.npz|FILE.mat", help="export A, B, E, K, names and the operating point")
    p.add_argument("--bode", metavar="DIR", help="draw the disturbance rejection (base rate to platform rate)")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=cmd_linearize)

    p = sub.add_parser("tune", help="search LQR weights on simulated runs, from the paper's initial ones")
    p.add_argument("scenario", help="bundled scenario name or path of a .toml file (a search runs it many times)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter (repeatable)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time of each evaluation [s]")
    p.add_argument("--seeds", default="0", metavar="N,N", help="training seeds (default 0)")
    p.add_argument("--evaluations", type=int, default=60, metavar="N", help="most evaluations (default 60)")
    p.add_argument("--out", metavar="FILE", help="weights file to write (default SCENARIO.weights.toml)")
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: seeds + 1, at most the cores)"
    )
    p.add_argument("--cluster", metavar="ADDRESS", help="evaluate on an existing Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=cmd_tune, seed=None)

    p = sub.add_parser("sweep", help="run a scenario over a parameter grid and seeds, in parallel; a results table")
    scenario_args(p)
    p.add_argument("--grid", action="append", metavar="KEY=V1,V2,...", help="values of one key (repeatable)")
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="seeds per grid point: seed .. seed+N-1")
    p.add_argument("--out", required=True, metavar="DIR", help="folder of the results table and run records")
    p.add_argument("--logs", action="store_true", help="also write each run's MCAP log under DIR/logs/")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time of each run [s]")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the cores)")
    p.add_argument("--cluster", metavar="ADDRESS", help="run on an existing Dask scheduler, e.g. tcp://host:8786")
    p.set_defaults(func=cmd_sweep, seed=None)

    p = sub.add_parser("compare", help="the nonlinear scene against the engine's and the paper's linear models")
    scenario_args(p, default="release")
    p.add_argument("--amplitudes", default="0.001,0.01,0.05,0.1", metavar="A1,A2", help="initial displacements [rad]")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the figures and MCAP logs")
    p.add_argument("--duration", type=float, metavar="S", help="simulated time of each run [s]")
    p.add_argument("--summary-json", metavar="FILE", help="write the figures to FILE as JSON")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=cmd_compare, seed=None)

    p = sub.add_parser("paper-model", help="the paper's linear model (4.1-4.2) against the engine's, entry by entry")
    scenario_args(p)
    p.add_argument("--summary-json", metavar="FILE", help="write the figures to FILE as JSON")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=cmd_paper_model)

    p = sub.add_parser("bench", help="speed against the bare engine, logging overhead, sweep throughput, memory",
                       add_help=False)  # fmt: skip
    p.set_defaults(func=None)  # main() hands its arguments to gyromj.bench.main, which has its own parser

    p = sub.add_parser("calibrate", help="the launcher's four figures (paper Figs. 6-7) from its spectra, in a second",
                       add_help=False)  # fmt: skip
    p.set_defaults(func=None)  # main() hands its arguments to gyromj.calibrate.main

    p = sub.add_parser("accuracy", help="the physics timestep by a study: closed-form laws and figures per timestep",
                       add_help=False)  # fmt: skip
    p.set_defaults(func=None)  # main() hands its arguments to gyromj.accuracy.main

    p = sub.add_parser("reproduce", help="every study of the paper and a report (report.md) against its claims",
                       add_help=False)  # fmt: skip
    p.set_defaults(func=None)  # main() hands its arguments to gyromj.reproduce.main

    p = sub.add_parser("info", help="summary of an MCAP log: duration, topics, counts, scenario, closed or not")
    p.add_argument("log", metavar="FILE.mcap")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("plot", help="PNG figures of an MCAP log")
    p.add_argument("log", metavar="FILE.mcap")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the PNG files (created)")
    p.add_argument("--force", action="store_true", help="replace existing outputs (once the new ones are complete)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("export-mjcf", help="write the resolved scene (numbers, operating point) as one MJCF file")
    scenario_args(p)
    p.add_argument("out", metavar="OUT.xml", help="the MJCF file to write")
    p.add_argument("--force", action="store_true", help="replace an existing OUT.xml (once the new one is complete)")
    p.set_defaults(func=cmd_export_mjcf)

    p = sub.add_parser("view", help="open MuJoCo's interactive viewer (needs a display)")
    scenario_args(p)
    p.set_defaults(func=cmd_view)
    return parser


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("gyromj")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def main(argv: list[str] | None = None) -> int:
    """The error boundary of every subcommand: bad input exits 2 with one line, a divergence 3, an
    interruption 128 + the signal (130 for Ctrl-C), never with a traceback."""
    from gyromj.errors import OutputWriteError, PhysicsError

    argv = sys.argv[1:] if argv is None else argv
    command = argv[0] if argv else "gyromj"
    try:
        if command == "bench":
            from gyromj.bench import main as bench

            return bench(argv[1:])
        if command == "calibrate":
            from gyromj.calibrate import main as calibrate

            return calibrate(argv[1:])
        if command == "accuracy":
            from gyromj.accuracy import main as accuracy

            return accuracy(argv[1:])
        if command == "reproduce":
            from gyromj.reproduce import main as reproduce

            return reproduce(argv[1:])
        parser = make_parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # named by the subcommand they were given to
            parser.subcommands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
        return args.func(args)
    except ValueError as exc:  # ConfigError and every other bad-input error
        if _caused_by_interrupt(exc):
            print(f"gyromj {command}: interrupted by SIGINT", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"gyromj {command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except PhysicsError as exc:
        print(f"gyromj {command}: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except OutputWriteError as exc:
        print(f"gyromj {command}: {exc}", file=sys.stderr)
        return EXIT_WRITE_FAILED
    except KeyboardInterrupt:  # Ctrl-C outside a run's own handling (start-up, imports)
        print(f"gyromj {command}: interrupted by SIGINT", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into `head` and the like
        return 0
    except Exception as exc:
        # Ctrl-C while a compiled extension initialises (import mujoco) surfaces as its ImportError
        if _caused_by_interrupt(exc):
            print(f"gyromj {command}: interrupted by SIGINT", file=sys.stderr)
            return EXIT_INTERRUPTED
        raise


def _caused_by_interrupt(exc: BaseException) -> bool:
    seen = exc.__cause__ or exc.__context__
    while seen is not None:
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen = seen.__cause__ or seen.__context__
    return False


if __name__ == "__main__":
    sys.exit(main())
