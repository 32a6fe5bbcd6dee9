"""Road profiles: ISO 8608 spectra, slope spectrum, seeds, track correlation, and the wheelbase delay."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, signal

from gyromj.components import RoadDriver
from gyromj.parameters import iso8608_gd0
from gyromj.road import Followers, RoadProfile, coherence, iso8608_psd, road_followers

from helpers import scenario

ISO = ["road.profile='iso8608'", "road.length=20000.0", "road.resolution=0.02"]


@pytest.fixture(scope="module")
def long_road():
    s = scenario(*ISO, "road.class='E'")
    return s, RoadProfile.of(s)


def octave_bands(low: float, high: float) -> list[tuple[float, float]]:
    edges = low * 2.0 ** np.arange(0, 12)
    return [(a, min(b, high)) for a, b in zip(edges[:-1], edges[1:]) if a < high]


def test_class_means_follow_iso_8608():  # the standard's table, 16e-6 * 4^k: round-off (measured exact)
    assert iso8608_gd0("A") == pytest.approx(16e-6)
    assert iso8608_gd0("E") == pytest.approx(4096e-6)
    assert iso8608_gd0("H") == pytest.approx(262144e-6)


@pytest.mark.parametrize("track", [0, 1])
def test_profile_matches_the_class_psd_in_octave_bands(long_road, track):
    # Sampled in space (20 km at 2 cm) and analysed with Welch (1.3 km Hann segments), the power in each
    # octave band over the ISO band matches the integral of Gd(n) over the same frequencies within 10 %: the
    # lowest bands hold a few Welch bins only (sampling spread several %); measured 3.6 % at worst.
    s, road = long_road
    f, psd = signal.welch(road.grid[track], fs=1.0 / road.spacing, nperseg=2**16)
    for low, high in octave_bands(*s.road.band):
        inside = (f >= low) & (f < high)
        measured = integrate.trapezoid(psd[inside], f[inside])
        expected = integrate.quad(lambda n: float(iso8608_psd(s.road, n)), f[inside][0], f[inside][-1])[0]
        assert measured == pytest.approx(expected, rel=0.10), (low, high)


def test_rms_matches_the_class_table(long_road):
    # ISO 8608 (docs/sources.md §7): sigma^2 = Gd(n0) n0^2 (1/n1 - 1/n2) over the band, 61 mm for class E
    s, road = long_road
    n1, n2 = s.road.band
    expected = np.sqrt(iso8608_gd0("E") * 0.1**2 * (1 / n1 - 1 / n2))
    # the sampling spread of one 20 km road (its variance sits in the longest waves, 1 / n1 = 91 m):
    # measured 0.58 %; 3 % is 5x
    assert road.grid.std(axis=1) == pytest.approx([expected, expected], rel=0.03)


def test_slope_spectrum_is_flat_for_waviness_two(long_road):
    # (2 pi n)^2 Gd(n) is constant for w = 2: the slope is white inside the band
    s, road = long_road
    slope = np.diff(road.grid[0]) / road.spacing
    f, psd = signal.welch(slope, fs=1.0 / road.spacing, nperseg=2**14)
    inside = (f >= 0.05) & (f <= 2.5)
    flat = (2 * np.pi * 0.1) ** 2 * iso8608_gd0("E")
    bands = [psd[(f >= a) & (f < b)].mean() for a, b in octave_bands(0.05, 2.5)]
    # the lowest octave holds ~16 bins of ~120 segments: 2.3 % sampling spread, 10 % is 4 sigma (measured
    # 0.57 % at worst)
    assert np.array(bands) == pytest.approx(flat, rel=0.10)
    # over the whole band: the first difference's sinc^2 loss (0.8 % at 2.5 /m) and 0.3 % sampling spread;
    # measured 0.23 %, 2 % is 9x
    assert psd[inside].mean() == pytest.approx(flat, rel=0.02)


def test_same_seed_same_road_other_seed_other_road():
    a = RoadProfile.of(scenario(*ISO, "seed=3")).grid
    b = RoadProfile.of(scenario(*ISO, "seed=3")).grid
    c = RoadProfile.of(scenario(*ISO, "seed=4")).grid
    assert np.array_equal(a, b)
    # independent 20 km roads correlate by 0.017 rms (9 pairs of seeds, measured): 0.05 is 3 sigma, the same
    # road reads 1; seeds 3 and 4 read 0.014
    assert abs(np.corrcoef(a[0], c[0])[0, 1]) < 0.05


def test_tracks_are_correlated_by_the_coherence_model(long_road):
    s, road = long_road
    f, coh = signal.coherence(road.grid[0], road.grid[1], fs=1.0 / road.spacing, nperseg=2**14)
    for n in (0.03, 0.3, 2.0):
        i = np.argmin(abs(f - n))
        expected = float(coherence(s.road, np.array(n), s.vehicle.track))
        # the coherence estimate over ~120 segments is biased up by ~1 / sqrt(120) = 0.09 where the true
        # coherence is low; measured +0.078 (0.3 /m), +0.066 (2 /m), -0.002 (0.03 /m)
        assert np.sqrt(coh[i]) == pytest.approx(expected, abs=0.12), n
    # the three points span the model: 0.03 at 2 /m, 0.90 at 0.03 /m
    assert expected < 0.2 < float(coherence(s.road, np.array(0.03), s.vehicle.track))


def test_rear_wheel_sees_the_front_input_delayed_by_wheelbase_over_speed():
    from gyromj.model import build

    speed = 8.0
    # a random (aperiodic) road: no shift but wheelbase / V_p lines the two wheels' inputs up
    s = scenario(*ISO, f"vehicle.speed={speed}", "road.fade_in=0.0", name="rest")
    scene = build(s)
    driver = RoadDriver(scene)
    data = scene.make_data()
    times = np.arange(0.0, 2.0, 1e-3)
    heights = []
    for t in times:
        data.time = t
        heights.append(driver.heights(data))
    heights = np.array(heights)  # fl, fr, rl, rr
    delay = s.vehicle.wheelbase / speed
    lag = int(round(delay / 1e-3))
    front, rear = heights[:, 0], heights[:, 2]
    scale = front.std()
    # the road's 2 cm grid interpolated at the two wheels: measured 3e-4 of the rms; 2e-3 is 7x
    assert np.abs(rear[lag:] - front[:-lag]).max() < 2e-3 * scale
    for wrong in (lag - 20, lag + 20):  # 20 ms off (16 cm): the inputs no longer line up, measured 1.4 x rms
        assert np.abs(rear[wrong:] - front[:-wrong]).max() > 0.5 * scale


def test_washboard_is_a_sinusoid_of_the_stated_wavelength():
    from gyromj.parameters import Road

    road = Road(profile="washboard", washboard_amplitude=0.02, washboard_wavelength=0.8, fade_in=0.0)
    profile = RoadProfile(road, front_axle_x=2.0, track=2.0, seed=0)
    s = 2.0 + np.linspace(0.0, 8.0, 8001)
    z = profile.height(s, np.ones_like(s))
    # the 1 mm samples fall on the crests (0.2 m + k 0.8 m): round-off only, measured exact
    assert np.abs(z).max() == pytest.approx(0.02, rel=1e-12)
    assert z == pytest.approx(0.02 * np.sin(2 * np.pi * (s - 2.0) / 0.8), abs=1e-12)  # round-off; exact


def test_bad_road_settings_name_the_field():
    from gyromj.scenario import ConfigError

    with pytest.raises(ConfigError, match="road.class"):
        scenario("road.class='Z'")
    with pytest.raises(ConfigError, match="road.band"):
        scenario("road.band=[2.0, 1.0]")
    with pytest.raises(ConfigError, match="road.profile"):
        scenario("road.profile='cobbles'")


@pytest.mark.parametrize("fade_in", [5.0, 0.0])
def test_the_run_loops_compiled_road_equals_the_vectorised_profile_bit_for_bit(fade_in):
    # RoadDriver moves the followers in one compiled call (gyromj.road.road_followers); the same
    # operations in the same order give the same doubles, not merely close ones: before the road starts,
    # in its fade-in, past it and past the profile's period
    profile = RoadProfile.of(scenario(f"road.fade_in={fade_in}", name="battlefield"))
    rng = np.random.default_rng(3)
    wheels, mocap = np.arange(4), np.array([2, 0, 3, 1])
    side = np.array([1.0, -1.0, 1.0, -1.0])
    for spread in (2.0, 10.0, 3 * profile.road.length):
        for _ in range(200):
            xpos = np.zeros((4, 3))
            xpos[:, 0] = profile.front_axle_x - 1.0 + rng.uniform(0.0, spread, 4)
            xpos[:, 1] = rng.normal(size=4)
            travelled = rng.uniform(0.0, 2.0)
            moved = np.full((4, 3), np.nan)
            grid = (profile.front_axle_x, profile.spacing, fade_in, profile.grid[0], profile.grid[1])
            road_followers(xpos, travelled, Followers(wheels, side > 0, mocap, *grid), moved)
            expected = profile.height(travelled + xpos[:, 0], side)
            assert moved[mocap, 2].tolist() == expected.tolist()
            assert moved[mocap, :2].tolist() == xpos[:, :2].tolist()
