"""The run's statistics against their definitions: streaming Welch against scipy, the launcher's filtered
acceleration figures against an offline computation, and the companion runs' bookkeeping."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from gyromj.statistics import LauncherFigures, LauncherVibration, StabilisationFigures, StreamingWelch
from gyromj.study import CONTROL_OFF, companions, merge
from gyromj.summary import RunSummary

from helpers import scenario


def test_streaming_welch_equals_scipy(rng):
    fs, segment = 1000.0, 1000
    x = rng.normal(size=(20_500, 2))
    welch = StreamingWelch(segment, 2, fs)
    for row in x:
        welch.add(row)
    used = segment // 2 * (welch.count + 1)  # the samples of the complete segments
    f, expected = signal.welch(x[:used], fs=fs, window="hann", nperseg=segment, noverlap=segment // 2, axis=0)
    assert welch.count == 40
    np.testing.assert_array_equal(welch.frequencies, f)  # the same bins: exact
    # the same sums in another order: round-off, measured 2.5e-15 (np.allclose's default atol, 1e-8, was 3e-5
    # of the smallest PSD value and hid the rtol)
    np.testing.assert_allclose(welch.psd(), expected, rtol=1e-12, atol=0)


def test_launcher_figures_are_the_filtered_differenced_gyro_over_the_window():
    # Run the vibration statistics beside an observer that keeps the raw gyro samples, then compute the
    # stated method offline (difference, 4th-order Butterworth at 100 Hz, std over the window).
    s = scenario(
        "road.profile='iso8608'", "vehicle.speed=10.0", "missiles.launch_count=2", "missiles.first_launch=1.2",
        "missiles.launch_interval=0.3", "duration=3.5", "sim.integrator='implicit'", "sim.timestep=0.001",
        "sim.progress=false", name="rest",
    )  # fmt: skip
    from gyromj.model import build
    from gyromj.study import run

    scene = build(s)
    rows = []
    result = run(s, scene=scene, observers=[lambda sc, d: rows.append((d.time, *d.sensor("pedestal_imu_gyro").data))])
    t, w = np.array(rows)[:, 0], np.array(rows)[:, 1:]
    acc = np.diff(w, axis=0) / s.sim.ctrl_dt
    filtered = signal.sosfilt(signal.butter(4, 100.0, fs=1000.0, output="sos"), acc, axis=0)
    start, end = 1.2 - 1.0, 1.5 + 2.0
    inside = (t[1:] >= start - 1e-9) & (t[1:] <= end + 1e-9)
    # the same arithmetic offline: measured exact; 1e-9 leaves room for the order of a streaming sum
    assert result.summary.to_dict()["sigma_accel_pedestal_pitch_rad_s2"] == pytest.approx(
        filtered[inside, 1].std(), rel=1e-9
    )
    assert result.summary.to_dict()["sigma_accel_pedestal_tilt_rad_s2"] == pytest.approx(
        filtered[inside, 0].std(), rel=1e-9
    )
    assert result.summary.to_dict()["launcher_window_s"] == pytest.approx([start, min(end, t[-1])])  # round-off


def test_companions_and_merge():
    s = scenario("study.seeds=3", "study.control_off_baseline=true", "control.mode='both'", "seed=4")
    runs = companions(s)
    assert list(runs) == ["seed5", "seed6", CONTROL_OFF]
    assert [runs[k].seed for k in runs] == [5, 6, 4]
    assert runs[CONTROL_OFF].control.mode == "none" and runs["seed5"].control.mode == "both"
    keys = [f"sigma_accel_{k}_rad_s2" for k in LauncherVibration.KEYS]

    def fake(seed, value):
        stabilisation = StabilisationFigures(value, value, 0.0, {"1": value}, 8, (1.0,), (value,))
        launcher = LauncherFigures(sigma=dict.fromkeys(LauncherVibration.KEYS, value), window_s=(0.0, 1.0))
        return RunSummary("t", seed, 1.0, 1.0, 1.0, 10, False, parts=(stabilisation, launcher))

    def ok(seed, value):
        return (fake(seed, value), None, None)

    merged = merge(s, fake(4, 1.0), {"seed5": ok(5, 2.0), "seed6": ok(6, 3.0), CONTROL_OFF: ok(4, -5.0)}).to_dict()
    assert merged[keys[0]] == pytest.approx(2.0)  # mean of 1, 2, 3: round-off
    assert merged[f"{keys[0]}_spread"] == pytest.approx(1.0)  # sample standard deviation over the seeds
    assert list(merged["launcher_per_seed"]) == ["4", "5", "6"]
    assert merged["isolation_db_control_off"] == {"1": -5.0}
    assert merged["isolation_curve_db"]["control_off_db"] == [-5.0]
    failed = merge(s, fake(4, 1.0), {"seed5": (None, "PhysicsError: boom", None)}).to_dict()
    assert failed["companion_runs"]["seed5"]["error"] == "PhysicsError: boom"
    # one seed left: no spread is measured, and the summary says why
    assert failed[f"{keys[0]}_spread"] is None
    assert failed["unmeasured"][f"{keys[0]}_spread"] == "one seed: no spread over seeds"


def test_no_companions_without_a_study():
    assert companions(scenario()) == {}
    # the baseline is of a controlled run only
    assert companions(scenario("study.control_off_baseline=true", "control.mode='none'")) == {}


@pytest.mark.parametrize("duration", [0.2, 3.0])
def test_a_fixed_base_is_not_measured_for_isolation_because_it_is_fixed_however_long_the_run(duration):
    # The isolation ratio compares the platform's motion with the base's; on a fixed base there is none,
    # so the reason is that, not the run's length (a short run used to say "too short", a long one
    # "the pedestal held still").
    from gyromj.statistics import StabilisationFigures
    from gyromj.study import run

    summary = run(scenario("sim.progress=false", name="release"), duration=duration).summary
    figures = summary.part(StabilisationFigures)
    assert figures.isolation_db is None
    assert figures.isolation_reason == "the base is fixed (fixed_base = true): no base motion to isolate from"
