"""Road profiles under the wheels.

The world frame travels with the vehicle at V_p, so the road slides under it: the wheel at longitudinal
position x (vehicle frame) sees the road height at distance V_p t + x. A rear wheel therefore sees the
front wheel's input delayed by wheelbase / V_p. Random ISO 8608 profiles come with the excitation issue.
"""

from __future__ import annotations

import numpy as np

from gyromj.parameters import Road


class RoadProfile:
    """Height of the road [m] at distance ``s`` [m] along it, for the left (+1) or right (-1) track."""

    def __init__(self, road: Road, front_axle_x: float):
        self.road = road
        self.bump_start = front_axle_x + road.bump_distance

    def height(self, s: np.ndarray, side: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        if self.road.profile == "flat":
            return np.zeros_like(s)
        # A cosine bump across both tracks: h = H/2 (1 - cos(2 pi u / L)) for 0 <= u <= L.
        u = s - self.bump_start
        inside = (u >= 0.0) & (u <= self.road.bump_length)
        bump = 0.5 * self.road.bump_height * (1.0 - np.cos(2.0 * np.pi * u / self.road.bump_length))
        return np.where(inside, bump, 0.0)
