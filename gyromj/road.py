"""Road profiles under the wheels.

The world frame travels with the vehicle at V_p, so the road slides under it: the wheel at longitudinal
position x (vehicle frame) sees the road height at distance V_p t + x. A rear wheel therefore sees the
front wheel's input delayed by wheelbase / V_p.

Profiles:

* ``flat``; ``bump``: one cosine bump across both tracks; ``washboard``: a sinusoidal corrugation across
  both tracks (deterministic, for tests);
* ``iso8608``: a random profile per ISO 8608 by harmonic superposition (docs/sources.md §7),
  z(x) = sum_k sqrt(2 Gd(n_k) dn) cos(2 pi n_k x + phi_k), on the frequencies n_k = k / length inside the
  band, with phases phi_k uniform from the seed. The sum is taken once, by an inverse FFT onto a grid of
  ``resolution`` spacing, and read back by linear interpolation; the profile is periodic with period
  ``length``. Gd(n0) is the class's geometric mean (not its upper limit, see docs/sources.md §7).

The two tracks are correlated: with c(n) = (1 + (2 pi n B / Omega_p)^w)^-p the coherence model of
Project Chrono's RandomSurfaceTerrain (B the track, w the waviness), the right track's harmonic k is
c z_left,k + sqrt(1 - c^2) z_independent,k, so both tracks have the class's PSD and their correlation
coefficient at wavenumber n is c(n): equal at long waves, independent at short ones.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from gyromj.compiled import njit, warm_up_with
from gyromj.parameters import Road, iso8608_gd0

N0 = 0.1  # cycle/m, the reference wavenumber of ISO 8608


def iso8608_psd(road: Road, n: np.ndarray) -> np.ndarray:
    """The class's displacement PSD Gd(n) [m^3] at wavenumbers n [cycle/m] (one-sided)."""
    return iso8608_gd0(road.road_class) * (np.asarray(n, dtype=float) / N0) ** (-road.waviness)


def coherence(road: Road, n: np.ndarray, track: float) -> np.ndarray:
    """Correlation coefficient of the left and right tracks at wavenumber n [cycle/m]."""
    omega = 2.0 * np.pi * np.asarray(n, dtype=float)
    return (1.0 + (omega * track / road.coherence_omega) ** road.waviness) ** (-road.coherence_exponent)


def iso8608_tracks(road: Road, seed: int, track: float) -> np.ndarray:
    """(2, N) heights [m] of the left and right tracks on the grid x = i * resolution, one period."""
    count = max(int(round(road.length / road.resolution)), 16)
    k = np.arange(count // 2 + 1)
    n = k / road.length
    inside = (n >= road.band[0]) & (n <= road.band[1])
    amplitude = np.zeros(k.size)
    amplitude[inside] = np.sqrt(2.0 * iso8608_psd(road, n[inside]) / road.length)
    rng = np.random.default_rng([seed, 8608])
    left, independent = (np.exp(1j * rng.uniform(0.0, 2.0 * np.pi, k.size)) for _ in range(2))
    c = np.where(inside, coherence(road, np.maximum(n, 1e-12), track), 0.0)
    right = c * left + np.sqrt(1.0 - c**2) * independent
    # irfft(C)[j] = (1/N) sum C_k e^(2 pi i k j / N): C_k = N/2 A_k e^(i phi_k) gives sum A_k cos(...)
    spectra = 0.5 * count * amplitude * np.stack([left, right])
    heights = np.fft.irfft(spectra, n=count, axis=1)
    return heights


class RoadProfile:
    """Height of the road [m] at distance ``s`` [m] along it, for the left (+1) or right (-1) track."""

    def __init__(self, road: Road, front_axle_x: float, track: float, seed: int):
        self.road = road
        self.bump_start = front_axle_x + road.bump_distance
        self.front_axle_x = front_axle_x
        if road.profile == "iso8608":
            self.grid = iso8608_tracks(road, seed, track)
            self.spacing = road.length / self.grid.shape[1]

    @classmethod
    def of(cls, scenario) -> RoadProfile:
        """The road of a scenario (its seed draws the random profile)."""
        v = scenario.vehicle
        return cls(scenario.road, front_axle_x=v.wheelbase / 2, track=v.track, seed=scenario.seed)

    def height(self, s: np.ndarray, side: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        road = self.road
        if road.profile == "flat":
            return np.zeros_like(s)
        if road.profile == "bump":
            # h = H/2 (1 - cos(2 pi u / L)) for 0 <= u <= L
            u = s - self.bump_start
            inside = (u >= 0.0) & (u <= road.bump_length)
            bump = 0.5 * road.bump_height * (1.0 - np.cos(2.0 * np.pi * u / road.bump_length))
            return np.where(inside, bump, 0.0)
        # Both remaining profiles start at the front axle's position at t = 0 and rise over fade_in.
        u = np.maximum(s - self.front_axle_x, 0.0)
        if road.profile == "washboard":
            z = road.washboard_amplitude * np.sin(2.0 * np.pi * u / road.washboard_wavelength)
        else:
            z = self.sample(u, side)
        if road.fade_in > 0 and u.min() < road.fade_in:  # (past the fade, skip its cost)
            z = z * (0.5 - 0.5 * np.cos(np.pi * np.clip(u / road.fade_in, 0.0, 1.0)))
        elif road.fade_in == 0:
            z = np.where(s >= self.front_axle_x, z, 0.0)
        return z

    def sample(self, distance: np.ndarray, side: np.ndarray) -> np.ndarray:
        """The ISO profile at ``distance`` [m] from its origin (periodic), linear between grid points."""
        position = np.asarray(distance, dtype=float) / self.spacing
        i0 = np.floor(position).astype(np.int64)
        frac = position - i0
        count = self.grid.shape[1]
        row = np.where(np.asarray(side) > 0, 0, 1)
        z0 = self.grid[row, i0 % count]
        z1 = self.grid[row, (i0 + 1) % count]
        return z0 + frac * (z1 - z0)


# ---------------------------------------------------------------------------------------------------
# Compiled (gyromj.compiled): one call a period


class Followers(NamedTuple):
    """The road followers' fixed data for :func:`road_followers`: wheels (4,) the wheels' body ids; left (4,)
    whether each is on the left track; mocap (4,) each follower's mocap id; start: where the profile starts
    (the front axle at t = 0) [m]; spacing: the grid's spacing [m]; fade_in: the length the profile rises
    over [m] (0: a step at start); left_track, right_track: the tracks' heights on the grid [m]."""

    wheels: np.ndarray
    left: np.ndarray
    mocap: np.ndarray
    start: float
    spacing: float
    fade_in: float
    left_track: np.ndarray
    right_track: np.ndarray


def _followers_example() -> tuple:
    i = np.zeros(1, dtype=np.int64)
    return (
        np.zeros((1, 3)),
        0.0,
        Followers(i, np.zeros(1, dtype=bool), i, 0.0, 1.0, 0.0, np.zeros(1), np.zeros(1)),
        np.zeros((1, 3)),
    )


@warm_up_with(_followers_example)
@njit
def road_followers(xpos: np.ndarray, travelled: float, f: Followers, mocap_pos: np.ndarray) -> None:
    """Each road follower under its wheel (mocap_pos[f.mocap[i]] at xpos[f.wheels[i]]'s x, y) at the height of
    an ISO 8608 road at distance travelled + x: gyromj.road.RoadProfile.height, operation for operation.
    The profile starts at f.start, linear between the grid's points f.spacing apart, and rises over
    f.fade_in by 1/2 - 1/2 cos(pi u / fade_in) (0: a step at start)."""
    wheels, left, mocap, start, spacing, fade_in, left_track, right_track = f
    n = wheels.shape[0]
    u = np.empty(n)
    z = np.empty(n)
    count = left_track.shape[0]
    for i in range(n):
        s = travelled + xpos[wheels[i], 0]
        u[i] = max(s - start, 0.0)
        track = left_track if left[i] else right_track
        position = u[i] / spacing
        i0 = math.floor(position)
        frac = position - i0
        z0 = track[i0 % count]
        z[i] = z0 + frac * (track[(i0 + 1) % count] - z0)
        if fade_in == 0 and not s >= start:
            z[i] = 0.0
    if fade_in > 0 and u.min() < fade_in:
        for i in range(n):
            z[i] = z[i] * (0.5 - 0.5 * math.cos(math.pi * min(max(u[i] / fade_in, 0.0), 1.0)))
    for i in range(n):
        mocap_pos[mocap[i], 0] = xpos[wheels[i], 0]
        mocap_pos[mocap[i], 1] = xpos[wheels[i], 1]
        mocap_pos[mocap[i], 2] = z[i]
