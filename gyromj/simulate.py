"""The headless run loop.

Every control period ``ctrl_dt`` the loop computes the forward quantities at the current state
(``mj_forward``: sensors, positions), moves the road followers to the road height under each wheel,
calls the controller (if any) and the observers, then advances the physics by ``ctrl_dt / timestep``
steps with ``mj_step(m, d, nstep=k)``: no Python runs per physics step. (``mj_step`` leaves the sensors
at the state before its last step, hence the one extra forward pass per control period.)
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np

from gyromj.model import CORNERS, GYRO_GIMBALS, PLATFORM_JOINTS, Scene, build
from gyromj.road import RoadProfile
from gyromj.salvo import Salvo
from gyromj.scenario import Scenario
from gyromj.statistics import LauncherVibration, Stabilisation

# Joints whose peak angle the summary reports (when present in the model).
PEAK_ANGLE_JOINTS = (
    *PLATFORM_JOINTS,
    *GYRO_GIMBALS,
    "vehicle_pitch",
    "vehicle_roll",
    "pedestal_pitch",
    "pedestal_tilt",
    "turret_pitch",
    "turret_tilt",
)
# MuJoCo warnings that mean the state can no longer be trusted.
FATAL_WARNINGS = np.array(
    [
        mujoco.mjtWarning.mjWARN_BADQACC,
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADCTRL,
        mujoco.mjtWarning.mjWARN_INERTIA,
    ],
    dtype=int,
)


class PhysicsError(RuntimeError):
    """The simulation diverged; the message names MuJoCo's warning and the simulated time."""

    def __init__(self, message: str, sim_time: float):
        super().__init__(message)
        self.sim_time = sim_time


Controller = Callable[[mujoco.MjModel, mujoco.MjData], None]


class Observer(Protocol):
    """Called once per control period, after the controller set ``d.ctrl`` and before the physics steps."""

    def __call__(self, scene: Scene, data: mujoco.MjData) -> None: ...


@dataclass
class RunResult:
    """What a run returns: its summary figures (stable keys), the scene and the final state."""

    summary: dict[str, Any]
    scene: Scene
    data: mujoco.MjData
    interrupted: bool = False


@dataclass
class RoadDriver:
    """Moves the four road followers under their wheels at the road height for distance V_p t."""

    scene: Scene
    profile: RoadProfile = field(init=False)

    def __post_init__(self) -> None:
        m, s = self.scene.model, self.scene.scenario
        self.mocap = np.array([m.body(f"road_{c}").mocapid[0] for c in CORNERS])
        self.wheels = np.array([m.body(f"wheel_{c}").id for c in CORNERS])
        self.side = np.array([1.0 if c[1] == "l" else -1.0 for c in CORNERS])
        self.speed = s.vehicle.speed
        self.profile = RoadProfile.of(s)
        self.flat = s.road.profile == "flat"

    def heights(self, data: mujoco.MjData) -> np.ndarray:
        """Road height under each wheel (fl, fr, rl, rr) at the current time, m."""
        x = data.xpos[self.wheels, 0]
        return self.profile.height(self.speed * data.time + x, self.side)

    def __call__(self, data: mujoco.MjData) -> None:
        pos = data.xpos[self.wheels]  # keep each tyre spring vertical under its wheel
        if self.flat:
            pos[:, 2] = 0.0
        else:
            pos[:, 2] = self.profile.height(self.speed * data.time + pos[:, 0], self.side)
        data.mocap_pos[self.mocap] = pos


class Peaks:
    """Running peaks of the summary's angles and torques (memory independent of the run's length).

    Gimbal angles are absolute; the launcher's angles (vehicle, pedestal, turret) are measured from the
    static equilibrium of the operating point, so that a peak is a vibration, not the static pose.
    """

    def __init__(self, scene: Scene, start: mujoco.MjData):
        m = scene.model
        self.joints = [j for j in PEAK_ANGLE_JOINTS if scene.has_joint(j)]
        self.qadr = np.array([m.joint(j).qposadr[0] for j in self.joints], dtype=int)
        gimbal = set(PLATFORM_JOINTS) | set(GYRO_GIMBALS)
        self.reference = np.array([0.0 if j in gimbal else start.qpos[a] for j, a in zip(self.joints, self.qadr)])
        self.angle = np.zeros(len(self.joints))
        self.actuators = [m.actuator(i).name for i in range(m.nu)]
        self.torque = np.zeros(m.nu)

    def update(self, data: mujoco.MjData) -> None:
        np.maximum(self.angle, np.abs(data.qpos[self.qadr] - self.reference), out=self.angle)
        np.maximum(self.torque, np.abs(data.actuator_force), out=self.torque)

    def summary(self) -> dict[str, Any]:
        return {
            "peak_angle_rad": {j: float(v) for j, v in zip(self.joints, self.angle)},
            "peak_torque_nm": {a: float(v) for a, v in zip(self.actuators, self.torque)},
        }


def check_physics(model: mujoco.MjModel, data: mujoco.MjData, seen: np.ndarray, t_before: float) -> None:
    """Raise PhysicsError if a fatal MuJoCo warning was raised since the last check, or the state is not
    finite. (MuJoCo resets the state on a bad acceleration, so the warning counter is what tells.)"""
    counts = data.warning.number
    if (counts[FATAL_WARNINGS] > seen[FATAL_WARNINGS]).any():
        w = int(next(w for w in FATAL_WARNINGS if counts[w] > seen[w]))
        raise PhysicsError(
            f"physics diverged in the control period starting at t = {t_before:.4f} s: MuJoCo warning "
            f"{mujoco.mjtWarning(w).name} (info {data.warning[w].lastinfo})",
            t_before,
        )
    if not np.isfinite(data.qvel).all():
        raise PhysicsError(f"physics diverged at t = {data.time:.4f} s: non-finite state", data.time)


class Progress:
    """One line on stderr every few seconds of wall time."""

    def __init__(self, duration: float, enabled: bool, every_s: float = 2.0):
        self.duration, self.enabled, self.every_s = duration, enabled, every_s
        self.start = self.last = time.perf_counter()

    def __call__(self, sim_time: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last >= self.every_s:
            self.last = now
            rtf = sim_time / max(now - self.start, 1e-9)
            print(
                f"  t = {sim_time:7.3f} / {self.duration:.3f} s ({100 * sim_time / self.duration:3.0f} %), "
                f"{rtf:.2f}x real time",
                file=sys.stderr,
                flush=True,
            )


def run(
    scenario: Scenario,
    *,
    scene: Scene | None = None,
    controller: Controller | None = None,
    observers: Sequence[Observer] = (),
    duration: float | None = None,
    stop: Callable[[], bool] | None = None,
) -> RunResult:
    """Run a scenario headless and return its summary.

    scenario: the validated scenario; scene: a prebuilt scene of it (built if None);
    controller(m, d): sets d.ctrl once per control period (zero-order hold); default: the scenario's
    platform controller when control.mode is not none (its summary() joins the run's summary);
    observers: called once per control period (logging); duration: override of scenario.duration [s];
    stop(): polled once per control period, a True ends the run early (marked ``interrupted``).
    Raises PhysicsError if the physics diverges.
    """
    scene = scene or build(scenario)
    m = scene.model
    d = scene.make_data()
    if controller is None and scenario.control.mode != "none":
        from gyromj.controllers.feedback import PlatformController

        controller = PlatformController(scene)
    duration = scenario.duration if duration is None else duration
    steps = scenario.steps_per_control
    n_control = math.ceil(round(duration / scenario.sim.ctrl_dt, 9))
    road = RoadDriver(scene)
    excitation = None
    if scenario.excitation.kind == "pedestal":
        from gyromj.excitation import PedestalExcitation

        excitation = PedestalExcitation(scene, d)
    salvo = Salvo(scene) if scenario.missiles.launch_count else None
    statistics = [Stabilisation(scene, d)]
    if not scenario.fixed_base and LauncherVibration.measurable(scenario):
        statistics.append(LauncherVibration(scene))
    observers = [*statistics, *observers]
    peaks = Peaks(scene, d)
    progress = Progress(duration, scenario.sim.progress)
    seen = d.warning.number.copy()

    interrupted = False
    wall_start = time.perf_counter()
    try:
        for _ in range(n_control):
            if stop is not None and stop():
                interrupted = True
                break
            mujoco.mj_forward(m, d)
            road(d)
            if salvo is not None:
                salvo(d)
            if excitation is not None:
                excitation(d)
            if controller is not None:
                controller(m, d)
            for observe in observers:
                observe(scene, d)
            t_before = d.time
            mujoco.mj_step(m, d, nstep=steps)
            check_physics(m, d, seen, t_before)
            peaks.update(d)
            progress(d.time)
    finally:
        if salvo is not None:
            salvo.close()
    wall = time.perf_counter() - wall_start

    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "sim_time_s": float(d.time),
        "wall_time_s": wall,
        "realtime_factor": float(d.time) / wall if wall > 0 else math.inf,
        "physics_steps": int(round(d.time / m.opt.timestep)),
        "interrupted": interrupted,
        **peaks.summary(),
    }
    if hasattr(controller, "summary"):
        summary.update(controller.summary())
    for part in (*statistics, salvo, excitation):
        if part is not None:
            summary.update(part.summary())
    return RunResult(summary=summary, scene=scene, data=d, interrupted=interrupted)
