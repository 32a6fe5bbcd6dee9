"""The launcher's spectral model (gyromj.spectral) and ``gyromj calibrate``: its parts against their
closed forms, its σ against a long time-domain run (slow), its command line."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from gyromj.cli import main
from gyromj.road import coherence, iso8608_tracks
from gyromj.spectral import (
    KEYS,
    aboard_weights,
    cross_spectrum,
    launcher_model,
    launcher_spectra,
    measurement,
    road_lines,
)

from helpers import scenario


def vibration(*overrides: str):
    return scenario(*overrides, name="launcher-vibration")


def test_the_roads_lines_carry_the_generated_roads_variance():
    # Parseval: the harmonic superposition puts Gd(n_k) dn on each line of the left track, so the lines'
    # powers sum to its variance (its grid is one whole period); round-off only (measured 4e-16). The right
    # track mixes the left's harmonic with an independent one (coherence c): its lines have that power
    # only in expectation (this seed's right track: 6 % less, in its few long waves).
    s = vibration()
    _, power = road_lines(s)
    left, _ = iso8608_tracks(s.road, s.seed, s.vehicle.track)
    assert np.mean(left**2) == pytest.approx(power.sum(), rel=1e-12)


def test_the_cross_spectrum_is_the_coherence_across_and_the_wheelbase_delay_along():
    s = vibration()
    model = launcher_model(s)
    n, _ = road_lines(s)
    spectrum = cross_spectrum(s, model, n)
    assert np.allclose(spectrum, spectrum.conj().transpose(0, 2, 1), rtol=0, atol=1e-15)  # Hermitian
    assert np.all(np.abs(np.diagonal(spectrum, axis1=1, axis2=2)) == 1.0)
    fl, fr, rl = 0, 1, 2  # CORNERS order: fl, fr, rl, rr
    np.testing.assert_allclose(np.abs(spectrum[:, fl, fr]), coherence(s.road, n, s.vehicle.track), rtol=1e-14)
    # front and rear on one track: the same road, the wheelbase later (phase 2 pi n L)
    wheelbase = model.wheel_x[fl] - model.wheel_x[rl]
    # at the static pose, the vehicle pitched a little under its load: measured 7.5e-6
    assert wheelbase == pytest.approx(s.vehicle.wheelbase, rel=3e-5)
    np.testing.assert_allclose(np.angle(spectrum[:, fl, rl] * np.exp(-2j * np.pi * n * wheelbase)), 0.0, atol=1e-9)


def test_the_measurement_is_a_first_difference_then_the_butterworth():
    s = vibration()
    dt = s.sim.ctrl_dt
    f = np.array([0.01, s.study.accel_lowpass])
    response = measurement(s, f)
    assert response[0] == pytest.approx(1.0, abs=1e-9)  # measured 1 - 3e-10 at 0.01 Hz
    # at the corner: the Butterworth's half power (bilinear design: exact at the corner) times the first
    # difference's sinc^2 (pi f T)
    sinc = math.sin(math.pi * f[1] * dt) / (math.pi * f[1] * dt)
    assert response[1] == pytest.approx(0.5 * sinc**2, rel=1e-9)


def test_the_window_is_shared_by_the_missile_counts_as_they_are_fired():
    s = vibration()
    weights = aboard_weights(s)
    times = s.launch_times
    window = times[-1] + s.study.window_after - (times[0] - s.study.window_before)
    assert sum(weights.values()) == pytest.approx(1.0, rel=1e-15)
    assert weights[4] == pytest.approx(s.study.window_before / window)
    assert weights[0] == pytest.approx(s.study.window_after / window)
    assert aboard_weights(vibration("missiles.launch_count=0")) == {4: 1.0}


def test_a_still_launcher_has_no_angular_acceleration_at_zero_frequency():
    # A constant road height lifts the launcher without turning it: H(f) -> 0 as f -> 0 (as f^2, since a
    # tilt is the second integral of its acceleration); at 1e-3 Hz measured 3e-9 of its 9 Hz peak.
    model = launcher_model(vibration())
    low, peak = np.abs(model.response(np.array([1e-3, 9.2]))).max(axis=(1, 2))
    assert low < 1e-6 * peak


@pytest.mark.slow
def test_the_spectral_sigma_matches_a_long_time_domain_run(tmp_path):
    # One whole period of the road (2000 m at 10 m/s = 200 s, about 2 minutes here), no salvo, the full
    # nonlinear scene with its gyro platform carried uncontrolled (the spectral model locks it).
    out = tmp_path / "td.json"
    overrides = ["--set", "missiles.launch_count=0", "--set", "study.seeds=1", "--set", "sim.progress=false"]
    assert (
        main(["run", "launcher-vibration", *overrides, "--duration", "200", "--no-log", "--summary-json", str(out)])
        == 0
    )
    measured = json.loads(out.read_text())
    s = vibration("missiles.launch_count=0")
    realized, expected = launcher_spectra(s, "realized").sigma, launcher_spectra(s, "expected").sigma
    for key in ("pedestal_pitch", "pedestal_tilt", "turret_pitch"):
        run = measured[f"sigma_accel_{key}_rad_s2"]
        # On this seed's own road the linear model meets the run within 1 % (measured on the calibrated
        # launcher 2026-12-18: +0.20, +0.98, -0.24 %; before it +0.55, +0.07, +0.52 %): the transfer
        # model, and the locked platform negligible (unlocked it moves these by < 0.05 %).
        assert realized[key] == pytest.approx(run, rel=0.01), key
    # The turret's tilt is not linear at class E on the calibrated launcher (narrow elements at +-0.275 m,
    # its CoM 0.39 m up, 42 mrad peak tilt): the run reads 6.8 % below the linear model (48.36 against
    # 51.89 rad/s^2; -0.01 % on the launcher before). The gap is the amplitude's: on a 50 s road it is 4.0 %
    # at class E and 1.4 % at class C (a quarter of the heights), where the other three move by 0.3-3.2 %
    # at both. Not reached: the 3 %; held here between 0 and 10 % so that it cannot grow unseen.
    run = measured["sigma_accel_turret_tilt_rad_s2"]
    assert 0.90 * realized["turret_tilt"] <= run <= realized["turret_tilt"]
    # The expectation over the road's phases against many roads: test_the_expected_sigma_is_the_mean_over_roads.
    # One road's figure sits off it by its own luck (this seed's pedestal pitch 3.3 % below: one standard
    # deviation of the seeds' 3.3 %), so it is not compared with one run.
    assert expected.keys() == realized.keys()


def test_the_expected_sigma_is_the_mean_over_roads():
    # The expected figure (the road's cross-spectral matrix: each track's ISO 8608 PSD, the tracks'
    # coherence, the wheelbase delay) against the rms over 40 seeds of each seed's own road through the
    # same linear model (which the slow test above holds within 1 % of a 200 s run of the full scene):
    # measured within 0.3 %; the seeds scatter by 1.4-4.2 %, so their mean is uncertain by up to 0.7 %
    # (4.2 % / sqrt(40)): 2 % is three of those.
    expected = launcher_spectra(vibration("missiles.launch_count=0"), "expected").sigma
    seeds = [launcher_spectra(vibration("missiles.launch_count=0", f"seed={k}"), "realized").sigma for k in range(40)]
    for key in KEYS:
        over_roads = math.sqrt(np.mean([sigma[key] ** 2 for sigma in seeds]))
        assert expected[key] == pytest.approx(over_roads, rel=0.02), key
        assert np.std([sigma[key] for sigma in seeds]) > 0  # 40 different roads, not one


def test_calibrate_prints_and_writes_the_four_figures(tmp_path, capsys):
    out, picture = tmp_path / "c.json", tmp_path / "spectra.png"
    assert main(["calibrate", "--summary-json", str(out), "--figure", str(picture)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    for key in KEYS:
        value = figures[f"spectral_sigma_accel_{key}_rad_s2"]
        assert value > 0 and f"{value:9.3f}" in printed
    assert figures["parameters_outside_bounds"] == []  # the bundled parameters are inside their bounds
    assert picture.stat().st_size > 20_000
    # nothing is replaced without --force, and bad input is one line naming the field
    assert main(["calibrate", "--summary-json", str(out)]) == 2
    assert main(["calibrate", "--set", "road.profile='flat'"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--summary-json" in err[0] and "road.profile" in err[1] and len(err) == 2


def test_the_fit_writes_the_point_it_found_inside_the_bounds(tmp_path, capsys):
    # A tiny search (one generation, 88 evaluations, unpolished, about 20 s): its scenario file, run through the
    # spectral model again, gives the objective the search reported, and every parameter is inside its bound.
    from gyromj.calibrate import PARAMETERS, carried_masses, current_values, outside_bounds
    from gyromj.statistics import PAPER_LAUNCHER_SIGMA as PAPER

    bundled = vibration()
    start = current_values(bundled, carried_masses(bundled))
    out, figures = tmp_path / "found.toml", tmp_path / "found.json"
    args = [
        "calibrate",
        "--fit",
        "--out",
        str(out),
        "--generations",
        "1",
        "--popsize",
        "2",
        "--no-polish",
        "--summary-json",
        str(figures),
    ]
    assert main(args) == 0
    fit = json.loads(figures.read_text())["fit"]
    s = scenario(name=str(out))
    assert s.name == "found"
    sigma = launcher_spectra(s).sigma
    mismatch = sum(math.log(sigma[k] / PAPER[k]) ** 2 for k in PAPER)
    assert mismatch == pytest.approx(fit["mismatch"], rel=1e-9)  # round-off of the file's repr'd floats
    # the objective adds the distance from the bundled values, each move a fraction of its bound's range
    distance = 0.0
    for b in PARAMETERS:
        scale = math.log if b.log else float
        bundled = min(max(start[b.key], b.low), b.high)
        distance += ((scale(fit["parameters"][b.key]["value"]) - scale(bundled)) / (scale(b.high) - scale(b.low))) ** 2
    assert fit["prior_distance"] == pytest.approx(distance, rel=1e-9)
    assert fit["objective"] == pytest.approx(mismatch + fit["prior_weight"] * distance, rel=1e-9)
    values = current_values(s, carried_masses(s))
    assert (
        outside_bounds(s, carried_masses(s)) == []
        and json.loads(figures.read_text())["parameters_outside_bounds"] == []
    )
    for b in PARAMETERS:
        assert b.low <= fit["parameters"][b.key]["value"] <= b.high
        # the file holds the point found (the damping as c from the ratio and the carried mass)
        assert values[b.key] == pytest.approx(fit["parameters"][b.key]["value"], rel=1e-9), b.key
    assert "parameters outside their bounds (docs/sources.md §4): none" in capsys.readouterr().out
    # no round-off noise in the file (0.30000000000000004 before): each fitted value to FIT_DIGITS digits
    found = tomllib.loads(out.read_text())
    written = [v for table in found.values() if isinstance(table, dict) for value in table.values()
               for v in (value if isinstance(value, list) else [value]) if isinstance(v, float)]  # fmt: skip
    assert written and all(float(f"{v:.6g}") == v for v in written)  # at most 6 significant digits


def test_parameters_outside_their_bounds_are_listed(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["calibrate", "--set", "pedestal.com_height=1.0", "--summary-json", str(out)]) == 0
    assert json.loads(out.read_text())["parameters_outside_bounds"] == ["pedestal.com_height"]
    printed = capsys.readouterr().out
    assert "outside their bounds (docs/sources.md §4): pedestal.com_height (1 m; bound 0.15-0.6)" in printed
    # a heavier pedestal also lowers its elements' damping ratio below its bound (zeta = c / sqrt(k m))
    assert main(["calibrate", "--set", "pedestal.mass=5000", "--summary-json", str(out), "--force"]) == 0
    assert json.loads(out.read_text())["parameters_outside_bounds"] == ["pedestal.mass", "pedestal.mount_damping_ratio"]
    # each element is checked, not their mean (the stiff one's damping ratio stays above 1 %: 1.02 %)
    uneven = "pedestal.mount_stiffness=[1e6, 1e6, 1e6, 6e6]"
    assert main(["calibrate", "--set", uneven, "--summary-json", str(out), "--force"]) == 0
    assert json.loads(out.read_text())["parameters_outside_bounds"] == ["pedestal.mount_stiffness"]
    assert "pedestal.mount_stiffness (1e+06, 1e+06, 1e+06, 6e+06 N/m; bound 100000-5e+06)" in capsys.readouterr().out
    for bad, names in (
        (["--fit"], "--out"),
        (["--out", "x.toml"], "--fit"),
        (["--fit", "--out", "x.toml", "--generations", "0"], "--generations"),
        (["--generations", "3"], "--generations"),  # a search's setting without the search
        (["--no-polish"], "--no-polish"),
        (["--fit", "--out", "x.toml", "--workers", "9999"], "--workers"),  # more processes than cores
        (["--fit", "--out", "x.toml", "--prior-weight", "2"], "--prior-weight"),  # the search would not move
        (["--set", "fixed_base=true"], "fixed_base"),  # no launcher to vibrate
    ):
        assert main(["calibrate", *bad]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and names in err


def test_the_binding_analysis_looks_past_each_bound_the_point_meets():
    # On the bundled launcher with its tyres at their softest bound (5e5 N/m) every figure lies below the
    # paper's (measured 0.24-0.33 of it): a softer tyre passes less of the road, so looking past that bound
    # lowers the figures further and raises the objective, and the bound does not bind. A parameter inside
    # its bound is not looked at.
    from gyromj.calibrate import BOUNDS, Objective, binding, current_values
    from gyromj.statistics import PAPER_LAUNCHER_SIGMA as PAPER

    objective = Objective("launcher-vibration", ["vehicle.tyre_stiffness=5e5"])
    values = current_values(objective.base, objective.carried)
    at_bound = {"vehicle.tyre_stiffness": "low", "pedestal.mass": None}
    found = binding(objective, values, at_bound)
    assert list(found) == ["vehicle.tyre_stiffness"]
    tyre = found["vehicle.tyre_stiffness"]
    low, high = BOUNDS["vehicle.tyre_stiffness"].low, BOUNDS["vehicle.tyre_stiffness"].high
    assert tyre["relaxed_value"] == pytest.approx(low * (low / high) ** 0.1, rel=1e-12)  # 10 % of the log range
    here = objective.sigma(objective.prior)
    assert all(here[k] < PAPER[k] for k in PAPER)
    assert all(tyre["ratios"][k] < here[k] / PAPER[k] for k in PAPER)
    assert tyre["objective_change"] > 0


def test_a_written_scenario_name_that_cannot_be_is_refused_before_the_search(tmp_path, capsys):
    # The file's name is the scenario's: refused before any work, and a file of the user's so named is
    # left as it was even with --force (before, the search ran and the file was replaced by one that
    # could not be loaded).
    mine = tmp_path / "my fit.toml"
    mine.write_text("# the user's\n")
    args = ["calibrate", "--fit", "--out", str(mine), "--force", "--generations", "1", "--popsize", "2"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err and "'my fit'" in err
    assert mine.read_text() == "# the user's\n"
