"""``gyromj run``: a scenario headless, its summary, its logs."""

from __future__ import annotations

import argparse
import math
import signal
import sys

from gyromj.cli.common import StopSignal, load_scenario, output_file, scenario_overrides, write_json
from gyromj.outputs import check_distinct  # standard library only: --help stays quick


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


# The slowest pacing: a 1 ms control period waits at most 1 s of wall time, when a stop is polled
MIN_RATE = 1e-3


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


def cmd_run(args: argparse.Namespace) -> int:
    from gyromj import scenario as scenarios
    from gyromj.console import log_lines, summary_lines
    from gyromj.errors import Interrupted, PhysicsError
    from gyromj.mcaplog import LogOptions
    from gyromj.outputs import default_log_path
    from gyromj.study import run_scenario

    s = load_scenario(args)
    summary_path = output_file(args.summary_json, "--summary-json", args) if args.summary_json is not None else None
    signal_every = _every(args.signal_rate, s.sim.ctrl_dt, "--signal-rate", None)
    tf_every = _every(args.tf_rate, s.sim.ctrl_dt, "--tf-rate", None)
    if args.no_log and (args.out or args.live or args.companion_logs):
        raise ValueError("--no-log cannot be combined with --out, --live or --companion-logs")
    record_path = None
    if args.record_pedestal is not None:
        record_path = output_file(args.record_pedestal, "--record-pedestal", args, (".npz",))
    _check_port(args.live_port, busy=args.live)
    if args.rate is not None and not (math.isfinite(args.rate) and (args.rate == 0 or args.rate >= MIN_RATE)):
        raise ValueError(
            f"--rate must be 0 (as fast as it goes) or at least {MIN_RATE:g} simulated seconds per second (a "
            f"control period then waits at most a second, so that Ctrl-C is heard), got {args.rate:g}"
        )
    pace = (1.0 if args.live else None) if args.rate is None else (args.rate or None)  # 0: unpaced
    if args.magnify is not None and not (math.isfinite(args.magnify) and 1.0 <= args.magnify <= 1e4):
        raise ValueError(f"--magnify must be a number from 1 to 10000, got {args.magnify:g}")
    log = None
    if not args.no_log:
        source = scenarios.resolve_path(args.scenario).read_text()
        if args.set or args.duration is not None or args.seed is not None:
            source += "\n# command-line overrides\n" + "".join(f"# --set {o}\n" for o in scenario_overrides(args))
        out = output_file(args.out, "--out", args, (".mcap",)) if args.out is not None else default_log_path(s.name)
        # --magnify unset: LogOptions' default, gyromj.foxscene.DEFAULT_MAGNIFICATION
        magnify = {"magnification": args.magnify} if args.magnify is not None else {}
        log = LogOptions(out, source, signal_every, tf_every, args.force, args.live, args.live_port,
                         companions=args.companion_logs, **magnify)  # fmt: skip
    from gyromj.study import companion_logs, companions

    if args.companion_logs and not companions(s):
        print(f"  --companion-logs: {s.name} has no companion runs (study.seeds, study.control_off_baseline)",
              file=sys.stderr)  # fmt: skip

    from gyromj.outputs import partial_path
    from gyromj.scenario import resolve_path

    outputs = {"--out": log.path if log else None, "--summary-json": summary_path, "--record-pedestal": record_path}
    for label, path in companion_logs(s, log).items():  # beside the run's log
        outputs[f"the {label} companion's log"] = path
    if log is not None:  # the name the log is written under until it is complete
        outputs["the log's temporary name"] = partial_path(log.path)
    outputs["the scenario file"] = resolve_path(args.scenario)  # (an input: never an output's path)
    check_distinct(outputs)

    def announce(text: str) -> None:
        print(f"  {text}", file=sys.stderr, flush=True)

    with StopSignal() as stop:
        try:
            options = {"log": log, "record_pedestal": record_path, "force": args.force, "announce": announce,
                       "pace": pace}  # fmt: skip
            result = run_scenario(s, stop=stop, **options)
        except Interrupted as exc:
            print(f"gyromj run: {exc} (by {signal.Signals(stop.received).name})", file=sys.stderr)
            return 128 + stop.received
        except PhysicsError:
            if log is not None:
                from gyromj.outputs import landing

                kept = landing(log.path, complete=False)  # (beside an existing log, which it never replaces)
                print(f"  log (up to the divergence) written to {kept}", file=sys.stderr)
            raise
        # a signal from here on (the outputs being written) is told as one that came after the run
        summary = result.summary
        for line in summary_lines(summary):
            print(line)
        if result.pedestal_record is not None:
            print(f"  pedestal motion recorded to {result.pedestal_record}")
        if summary_path is not None:  # an interrupted run's never replaces an existing file (FILE.partial beside it)
            written = write_json(summary_path, summary.to_dict(), args, complete=not summary.interrupted)
            print(f"  summary written to {written}")
        files = log_lines(summary)
        if stop.received is not None:
            name = signal.Signals(stop.received).name
            from gyromj.study import CompanionFigures

            companions = summary.part(CompanionFigures)
            logged = summary.log is not None or any(r.log is not None for r in (companions.runs if companions else ()))
            logs = ("; every log was closed and holds everything simulated up to then:" if logged
                    else "; no log was written (--no-log):")  # fmt: skip
            when = f"at t = {summary.sim_time_s:.3f} s"
            if not summary.interrupted:  # the signal came as the run ended: nothing of it was cut short
                when, logs = "after the run completed", "; its outputs are complete" + (":" if logged else "")
            print(f"gyromj run: interrupted by {name} {when}{logs}", file=sys.stderr)
            for line in files:
                print(line, file=sys.stderr)
            return 128 + stop.received
        for line in files:
            print(line)
    if stop.received is not None:  # a signal as the last lines were printed: the run and its outputs are done
        name = signal.Signals(stop.received).name
        print(f"gyromj run: interrupted by {name} after the run completed; its outputs are complete", file=sys.stderr)
        return 128 + stop.received
    return 0
