"""The realisable loop against the ideal one: the same scenario with the controller's state from the
ideal sensors, from the realisable sensors as read (no filter), and from the Kalman filter on them, and
with control off; a figure and a JSON of their figures.

    .venv/bin/python scripts/estimator_comparison.py --out docs/estimator            # 60 s, 4 runs
    .venv/bin/python scripts/estimator_comparison.py --out /tmp/cmp --duration 5 --set sensors.grade=navigation

Writes DIR/comparison.png (the platform's true inertial error against time, and the isolation ratio
against frequency) and DIR/comparison.json (each run's figures). DIR must not exist unless --force
(then the files are moved into it, replacing those of the same names only).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

CASES = {
    # label: overrides on top of the scenario's
    "ideal sensors": ["control.state_source=ideal"],
    "realisable sensors, no filter": ["control.state_source=sensors"],
    "realisable sensors, Kalman filter": ["control.state_source=estimator"],
    "control off": ["control.mode=none"],
}
EVERY = 10  # record the error every 10 control periods (10 ms): 6000 points a minute


def run_case(scenario: str, overrides: list[str], duration: float | None) -> dict:
    """One run: its summary's figures and the platform's true inertial error norm over time."""
    import gyromj
    from gyromj.model import sensor_slice
    from gyromj.rotations import euler

    s = gyromj.load_scenario(scenario, [*overrides, "sim.progress=false"])
    times, errors = [], []
    count = [0]

    def observe(scene, d):
        if count[0] % EVERY == 0:
            quat = d.sensordata[sensor_slice(scene.model, "platform_attitude")]
            times.append(d.time)
            errors.append(float(np.linalg.norm(euler(*quat.tolist()))))
        count[0] += 1

    summary = gyromj.run(s, observers=[observe], duration=duration).summary.to_dict()
    keys = ("platform_rms_error_rad", "estimation_rms_error_rad", "gyro_drift_rad_per_min", "isolation_db",
            "isolation_curve_db", "state_source", "control_mode", "sim_time_s")  # fmt: skip
    return {"figures": {k: summary.get(k) for k in keys}, "t": times, "error": errors}


def draw(results: dict[str, dict], title: str, path: Path) -> None:
    from gyromj.figures import subplots

    fig, (left, right) = subplots(1, 2, figsize=(13, 5))
    for label, r in results.items():
        rms = r["figures"]["platform_rms_error_rad"]
        left.semilogy(r["t"], 1e3 * np.maximum(r["error"], 1e-9), lw=0.6, label=f"{label} (rms {1e3 * rms:.3g} mrad)")
        curve = r["figures"]["isolation_curve_db"]
        if curve and curve["frequency_hz"]:
            right.semilogx(curve["frequency_hz"], curve["isolation_db"], "o-", ms=2.5, label=label)
    left.set_xlabel("time [s]")
    left.set_ylabel("platform inertial attitude error, norm [mrad]")
    left.set_ylim(1e-3, None)
    left.grid(True, which="both", alpha=0.3)
    left.legend(fontsize=8)
    if not any((r["figures"]["isolation_curve_db"] or {}).get("frequency_hz") for r in results.values()):
        right.text(0.5, 0.5, "isolation not measured\n(the run is too short for its Welch segments)",
                   transform=right.transAxes, ha="center", va="center")  # fmt: skip
    right.axhline(-20.0, color="k", lw=0.8, ls=":", label="-20 dB")
    right.axvspan(1.0, 10.0, color="0.9", zorder=0)
    right.set_xlim(0.5, 50.0)
    right.set_xlabel("frequency [Hz]")
    right.set_ylabel("platform / pedestal inertial rate [dB]")
    right.grid(True, which="both", alpha=0.3)
    right.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", default="battlefield-estimator")
    parser.add_argument("--out", required=True, type=Path, help="folder to write (must not exist unless --force)")
    parser.add_argument("--duration", type=float, help="simulated time of each run [s]")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override (repeatable)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--force",
        action="store_true",
        help="write into an existing DIR (its files of the same names replaced once all are complete)",
    )
    args = parser.parse_args(argv)

    import gyromj
    from gyromj.outputs import check_folder, replacing_folder

    try:
        check_folder(args.out, "--out", args.force)
        s = gyromj.load_scenario(args.scenario, args.set)  # bad input: one line, before any run
        for overrides in CASES.values():
            gyromj.load_scenario(args.scenario, [*args.set, *overrides])
        if args.duration is not None and args.duration <= 0:
            raise gyromj.ConfigError(f"--duration must be > 0, got {args.duration:g}")
    except (gyromj.ConfigError, ValueError) as exc:
        print(f"estimator_comparison: {exc}", file=sys.stderr)
        return 2
    with ProcessPoolExecutor(max_workers=max(args.workers, 1)) as pool:
        futures = {
            label: pool.submit(run_case, args.scenario, [*args.set, *o], args.duration) for label, o in CASES.items()
        }
        results = {label: f.result() for label, f in futures.items()}
    duration = args.duration or s.duration
    command = shlex.join(["scripts/estimator_comparison.py", *(argv if argv is not None else sys.argv[1:])])
    with replacing_folder(args.out, args.force) as folder:
        draw(
            results,
            f"{s.name}, {duration:g} s: the controller's state from ideal sensors, raw sensors, a Kalman filter",
            folder / "comparison.png",
        )
        record = {"command": command, "scenario": s.name, "duration_s": duration, "overrides": args.set,
                  "runs": {label: r["figures"] for label, r in results.items()}}  # fmt: skip
        (folder / "comparison.json").write_text(json.dumps(record, indent=2) + "\n")
    for label, r in results.items():
        f = r["figures"]
        iso = f["isolation_db"] or {}
        estimate = f["estimation_rms_error_rad"]
        estimate = f"{1e3 * estimate['total']:.3f} mrad" if estimate else "none (no controller)"
        at = ", ".join(f"{k} Hz {iso[k]:.1f} dB" for k in ("1", "10") if k in iso) or "not measured (run too short)"
        print(f"{label:34s} platform rms {1e3 * f['platform_rms_error_rad']:.3f} mrad, estimate rms {estimate}, "
              f"isolation {at}")  # fmt: skip
    print(f"wrote {args.out}/comparison.png and comparison.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
