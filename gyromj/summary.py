"""The summary of a run: a frozen record made of its components' parts.

Each run component (the controller, the statistics, the salvo ...) reports one frozen *part*; the run
loop puts them together with the run's own figures into a :class:`RunSummary`. ``to_dict()`` writes the
stable JSON keys of ``--summary-json`` (the table in ``docs/summary.md``), the same keys as the first
release. A figure that a run could not measure is ``None`` (JSON ``null``) and its key is listed under
``unmeasured`` with the reason, never a number.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar


@dataclass(frozen=True)
class Part:
    """One component's figures. Subclasses define ``to_dict()`` (their stable keys) and may list
    figures they could not measure in ``unmeasured`` (key -> reason)."""

    def to_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    @property
    def unmeasured(self) -> Mapping[str, str]:
        return {}


P = TypeVar("P", bound=Part)

# The log states a summary reports: closed with the run's summary (complete); closed early on SIGINT or
# SIGTERM (interrupted) or at a divergence (diverged); or not closed (the run or its writer failed).
LOG_STATES = ("complete", "interrupted", "diverged", "failed")


@dataclass(frozen=True)
class LogRecord:
    """A log file a run wrote, and in what state it was left."""

    path: str
    state: str  # one of LOG_STATES


@dataclass(frozen=True)
class RunSummary:
    """A run's figures: its own (time, steps) and its components' parts.

    sim_time_s: simulated time reached [s]; wall_time_s: wall-clock time of the loop [s];
    realtime_factor: their ratio [-]; physics_steps: engine steps taken; interrupted: the run was
    stopped early (SIGINT, SIGTERM or a stop request).
    """

    scenario: str
    seed: int
    sim_time_s: float
    wall_time_s: float
    realtime_factor: float
    physics_steps: int
    interrupted: bool
    parts: tuple[Part, ...] = ()
    log: LogRecord | None = None

    def part(self, kind: type[P]) -> P | None:
        """The part of that type, or None if no component of the run reported one."""
        if not isinstance(kind, type):
            from gyromj.errors import ArgumentTypeError

            raise ArgumentTypeError(f"kind must be a Part class such as gyromj.summary.PeakFigures, got {kind!r}")
        for p in self.parts:
            if isinstance(p, kind):
                return p
        return None

    def with_part(self, new: Part) -> RunSummary:
        """A copy with ``new`` in place of the part of its type (added if there was none)."""
        kept = tuple(p for p in self.parts if type(p) is not type(new))
        return dataclasses.replace(self, parts=(*kept, new))

    def with_log(self, log: LogRecord | None) -> RunSummary:
        return dataclasses.replace(self, log=log)

    @property
    def unmeasured(self) -> dict[str, str]:
        out: dict[str, str] = {}
        for p in self.parts:
            out.update(p.unmeasured)
        return out

    def to_dict(self) -> dict[str, Any]:
        """The stable keys of ``--summary-json`` (docs/summary.md)."""
        out: dict[str, Any] = {
            "scenario": self.scenario,
            "seed": self.seed,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": self.realtime_factor,
            "physics_steps": self.physics_steps,
            "interrupted": self.interrupted,
        }
        for p in self.parts:
            out.update(p.to_dict())
        if self.log is not None:
            out["log"] = self.log.path
            out["log_state"] = self.log.state
        out["unmeasured"] = dict(sorted(self.unmeasured.items()))
        return out


@dataclass(frozen=True)
class PeakFigures(Part):
    """Running peaks over the run. angle_rad: |joint angle - its rest| [rad] of each joint (relative to its
    parent body): the platform's gimbals from the angles that hold it level on the static pose, the gyros'
    gimbals from their null, the launcher's joints from the static equilibrium; torque_nm: |applied
    actuator force| [N m] of each actuator."""

    angle_rad: Mapping[str, float] = field(default_factory=dict)
    torque_nm: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"peak_angle_rad": dict(self.angle_rad), "peak_torque_nm": dict(self.torque_nm)}


NO_ROTOR = "no rotor, or no simulated time"


@dataclass(frozen=True)
class GyroDriftFigures(Part):
    """rad_per_min: each rotor's spin axis, the angle it turned through in space over the run divided by
    the run's length [rad/min]; None, with its reason, without rotors or simulated time, on a run shorter
    than a second, or where the platform is moved by design (a commanded cone, a start away from level)."""

    rad_per_min: Mapping[str, float] | None
    reason: str = ""

    @property
    def unmeasured(self) -> Mapping[str, str]:
        return {} if self.rad_per_min is not None else {"gyro_drift_rad_per_min": self.reason or "not measured"}

    def to_dict(self) -> dict[str, Any]:
        return {"gyro_drift_rad_per_min": None if self.rad_per_min is None else dict(self.rad_per_min)}
