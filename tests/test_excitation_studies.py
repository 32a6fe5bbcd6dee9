"""The excitation studies end to end: stabilisation on the move (battlefield) and the calibrated launcher
vibration (launcher-vibration, slow: five seeds of the full scene)."""

from __future__ import annotations

import json

import pytest

from gyromj.cli import main
from gyromj.statistics import PAPER_LAUNCHER_SIGMA as PAPER


def run_summary(tmp_path, *args: str) -> dict:
    out = tmp_path / "summary.json"
    assert main(["run", *args, "--no-log", "--summary-json", str(out)]) == 0
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def battlefield(tmp_path_factory):
    # 12 s (23 Welch averages) with the salvo from 3 s, and the control-off run of the same seed beside it
    return run_summary(
        tmp_path_factory.mktemp("bf"), "battlefield", "--duration", "12", "--set", "missiles.first_launch=3.0"
    )


def test_battlefield_holds_the_platform_within_a_milliradian(battlefield):
    # the targets of docs/design.md ("Stabilisation on the move"): 1 mrad rms, and an error at least 10x
    # below the pedestal's motion; measured here (12 s) 0.30 mrad and 63x
    assert battlefield["platform_rms_error_rad"] <= 1e-3
    assert battlefield["pedestal_rms_angle_rad"] >= 10 * battlefield["platform_rms_error_rad"]
    assert all(launch["exit_time_s"] is not None for launch in battlefield["launches"])


def test_battlefield_isolation_closed_loop_and_against_control_off(battlefield):
    closed, off = battlefield["isolation_db"], battlefield["isolation_db_control_off"]
    assert set(closed) == set(off) == {"1", "2", "5", "10", "20"}
    # the design targets: -20 dB or better to 10 Hz, 10 dB below control off to 5 Hz; measured (12 s)
    # -29.2 to -39.1 dB, and 13.1 to 29.2 dB below control off
    for f in ("1", "2", "5", "10"):
        assert closed[f] <= -20.0, f
    for f in ("1", "2", "5"):
        assert closed[f] <= off[f] - 10.0, f
    assert battlefield["companion_runs"]["control-off"]["error"] is None
    curve = battlefield["isolation_curve_db"]
    assert len(curve["frequency_hz"]) == len(curve["isolation_db"]) == len(curve["control_off_db"]) == 50


@pytest.mark.slow
def test_launcher_vibration_reports_five_seeds_near_the_paper(tmp_path):
    summary = run_summary(tmp_path, "launcher-vibration")
    assert list(summary["launcher_per_seed"]) == ["0", "1", "2", "3", "4"]
    ratios = {k: summary[f"sigma_accel_{k}_rad_s2"] / v for k, v in PAPER.items()}
    for key in PAPER:  # 0 would be five runs of one seed; measured 7-29 % of the mean
        assert summary[f"sigma_accel_{key}_rad_s2_spread"] > 0
    # The paper's four figures within its +-15 % (issue 15): the calibrated launcher (docs/design.md, "The
    # launcher-vibration study and its calibration"), measured 1.045, 1.050, 1.058, 0.915 on 2026-12-18.
    # The turret's tilt is the closest to the band: its five-seed mean is uncertain by about 13 %.
    for key in PAPER:
        assert ratios[key] == pytest.approx(1.0, abs=0.15), key
