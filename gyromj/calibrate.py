"""``gyromj calibrate [SCENARIO]``: the launcher's four figures (paper Figs. 6-7) from its spectra.

Prints the spectral estimate (gyromj.spectral) of the standard deviations of the pedestal's and turret's
angular accelerations in pitch and tilt for the scenario's parameters, beside the paper's, and the time
it took (about a second: the figure a calibration can afford to evaluate many times). ``--summary-json F``
writes them; ``--figure F.png`` draws the four acceleration PSDs with their dominant frequencies.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from gyromj.statistics import PAPER_LAUNCHER_SIGMA as PAPER

LABELS = {
    "pedestal_pitch": "pedestal pitch",
    "pedestal_tilt": "pedestal tilt",
    "turret_pitch": "turret pitch",
    "turret_tilt": "turret tilt",
}


def summary(spectra, seconds: float) -> dict:
    """The command's figures under stable keys (docs/summary.md)."""
    out: dict = {f"spectral_sigma_accel_{k}_rad_s2": v for k, v in spectra.sigma.items()}
    out["spectral_dominant_frequency_hz"] = spectra.dominant_hz()
    out["spectral_missiles_aboard_weights"] = {str(k): v for k, v in sorted(spectra.weights.items())}
    out["paper_sigma_accel_rad_s2"] = dict(PAPER)
    out["wall_time_s"] = seconds
    # the plausibility bounds come with the calibration itself (issue 15): none to be outside of yet
    out["parameters_outside_bounds"] = None
    out["unmeasured"] = {"parameters_outside_bounds": "no plausibility bounds are set yet (the calibration search)"}
    return out


def figure(spectra, title: str, path: Path) -> None:
    """The four acceleration PSDs (as the run measures them), each with its dominant frequency."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True, layout="constrained")
    dominant = spectra.dominant_hz()
    for ax, (i, key) in zip(axes.flat, enumerate(PAPER)):
        ax.semilogy(spectra.frequency_hz, spectra.psd[:, i], lw=0.8)
        ax.axvline(dominant[key], color="tab:red", lw=0.8, ls=":")
        ax.set_title(
            f"{LABELS[key]}: σ {spectra.sigma[key]:.2f} rad/s² (paper {PAPER[key]:.2f}), peak {dominant[key]:.2f} Hz",
            fontsize=9,
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.set_ylim(bottom=max(spectra.psd[:, i].max() * 1e-5, 1e-12))
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    for ax in axes[:, 0]:
        ax.set_ylabel("PSD [(rad/s²)²/Hz]")
    fig.suptitle(f"{title}: launcher angular accelerations (body axes), spectral model")
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from gyromj.cli import Parser
    from gyromj.outputs import check_distinct, check_file, replacing, write_text
    from gyromj.scenario import load
    from gyromj.spectral import launcher_spectra

    parser = Parser(prog="gyromj calibrate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenario", nargs="?", default="launcher-vibration")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override")
    parser.add_argument("--summary-json", metavar="FILE", help="write the figures to FILE as JSON")
    parser.add_argument("--figure", metavar="FILE.png", help="draw the four PSDs to FILE.png")
    parser.add_argument(
        "--force", action="store_true", help="replace existing outputs (once the new ones are complete)"
    )
    args = parser.parse_args(argv)
    summary_path = check_file(args.summary_json, "--summary-json", args.force) if args.summary_json else None
    figure_path = check_file(args.figure, "--figure", args.force, (".png",)) if args.figure else None
    check_distinct({"--summary-json": summary_path, "--figure": figure_path})
    s = load(args.scenario, args.set)
    start = time.perf_counter()
    spectra = launcher_spectra(s)
    seconds = time.perf_counter() - start
    dominant = spectra.dominant_hz()
    print(f"scenario {s.name}: launcher angular accelerations from the spectral model (rad/s², body axes)")
    print(f"  {'figure':<16} {'paper':>9} {'spectral':>9} {'ratio':>7} {'peak Hz':>8}")
    for key, value in spectra.sigma.items():
        print(f"  {LABELS[key]:<16} {PAPER[key]:9.3f} {value:9.3f} {value / PAPER[key]:7.3f} {dominant[key]:8.2f}")
    aboard = ", ".join(f"{k}: {w:.0%}" for k, w in sorted(spectra.weights.items(), reverse=True))
    print(f"  missiles aboard over the statistics' window: {aboard}")
    print(f"  computed in {seconds:.2f} s")
    if figure_path is not None:
        with replacing(figure_path, args.force) as temporary:
            figure(spectra, s.name, temporary)
        print(f"  figure written to {figure_path}")
    if summary_path is not None:
        write_text(summary_path, json.dumps(summary(spectra, seconds), indent=2) + "\n", args.force)
        print(f"  summary written to {summary_path}")
    return 0
