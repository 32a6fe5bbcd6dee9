"""The run components' protocol, and the small components every run has (road, peaks, progress).

A run is a list of components (put together by :func:`gyromj.assembly.assemble`); the run loop
(:func:`gyromj.simulate.loop`) knows nothing else of them. Each component may define any of:

* ``start(scene, data)``: once, at the operating point, before the first control period;
* ``before_step(data)``: every control period, after ``mj_forward`` and before the physics steps
  (in the list's order: the road moves, the salvo and the excitation apply their forces, the
  controller sets ``d.ctrl``, then the statistics and the loggers read the period's state);
* ``after_step(data)``: every control period, after the physics steps;
* ``summary() -> Part | None``: its figures, once the run has ended;
* ``end()``: always, also when the run fails: give back what it borrowed (the salvo restores the
  model's masses). Files are closed by whoever opened them, once the whole summary is known.

What the controller decided in a period is data it emits, its ``record`` (a
:class:`gyromj.controllers.record.ControlRecord`,
which it rewrites every period); a component that logs or judges it defines ``read_control(record)``,
and :func:`gyromj.assembly.assemble` hands it the run's controller's record (zeros without one) once
the run's components are known.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Protocol

import mujoco
import numpy as np

from gyromj.compiled import bind, njit, warm_up_with
from gyromj.controllers.record import ControlRecord
from gyromj.model import Scene, set_platform_attitude
from gyromj.names import CORNERS, GYRO_GIMBALS, PEAK_ANGLE_JOINTS, PLATFORM_JOINTS, SPIN_JOINTS
from gyromj.progress import on_terminal
from gyromj.road import Followers, RoadProfile, road_followers
from gyromj.summary import NO_ROTOR, GyroDriftFigures, Part, PeakFigures


class Component(Protocol):
    """What the run loop may call. A component defines the methods it needs; the loop calls only those
    (see the module's docstring)."""

    def start(self, scene: Scene, data: mujoco.MjData) -> None: ...

    def before_step(self, data: mujoco.MjData) -> None: ...

    def after_step(self, data: mujoco.MjData) -> None: ...

    def summary(self) -> Part | None: ...

    def end(self) -> None: ...

    def read_control(self, record: ControlRecord) -> None: ...


class RoadDriver:
    """Moves the four road followers under their wheels at the road height for distance V_p t."""

    def __init__(self, scene: Scene):
        m, s = scene.model, scene.scenario
        self.mocap = np.array([m.body(f"road_{c}").mocapid[0] for c in CORNERS], dtype=np.int64)  # (as compiled)
        self.wheels = np.array([m.body(f"wheel_{c}").id for c in CORNERS])
        self.side = np.array([1.0 if c[1] == "l" else -1.0 for c in CORNERS])
        self.speed = s.vehicle.speed
        self.profile = RoadProfile.of(s)
        # an ISO road moves its followers in one compiled call (gyromj.road.road_followers), and so does a
        # flat one (a track of zeros); the bump and the washboard take numpy's cos and sin
        self.compiled = s.road.profile in ("iso8608", "flat")
        self.left = self.side > 0
        if s.road.profile == "iso8608":
            p = self.profile
            grid = (p.front_axle_x, p.spacing, float(s.road.fade_in), p.grid[0], p.grid[1])
        else:
            grid = (0.0, 1.0, 0.0, np.zeros(1), np.zeros(1))
        self.followers = Followers(self.wheels.astype(np.int64), self.left, self.mocap, *grid)
        self.move = None  # road_followers bound to the run's types (on the first period)

    def heights(self, data: mujoco.MjData) -> np.ndarray:
        """Road height under each wheel (fl, fr, rl, rr) at the current time, m."""
        x = data.xpos[self.wheels, 0]
        return self.profile.height(self.speed * data.time + x, self.side)

    def before_step(self, data: mujoco.MjData) -> None:
        xpos, travelled = data.xpos, self.speed * data.time
        if self.compiled:
            if self.move is None:
                self.move = bind(road_followers, xpos, travelled, self.followers, data.mocap_pos)
            self.move(xpos, travelled, self.followers, data.mocap_pos)
            return
        pos = xpos[self.wheels]  # keep each tyre spring vertical under its wheel
        pos[:, 2] = self.profile.height(travelled + pos[:, 0], self.side)
        data.mocap_pos[self.mocap] = pos


class Peaks:
    """Running peaks of the summary's angles and torques (memory independent of the run's length).

    Each angle is measured from where the joint rests when the platform holds its attitude: the launcher's
    (vehicle, pedestal, turret) from the static equilibrium of the operating point, the platform's gimbals
    from the angles that hold it level on that static pose (not their null: a run at rest showed its
    4.29 mrad of pitch as a peak), the gyros' gimbals from their null, where they rest. A peak is then a
    motion, not the static pose.
    """

    def __init__(self, scene: Scene):
        m = scene.model
        self.joints = [j for j in PEAK_ANGLE_JOINTS if scene.has_joint(j)]
        self.qadr = np.array([m.joint(j).qposadr[0] for j in self.joints], dtype=int)
        self.actuators = [m.actuator(i).name for i in range(m.nu)]
        self.angle = np.zeros(len(self.joints))
        self.torque = np.zeros(m.nu)
        self.reference = np.zeros(len(self.joints))

    def start(self, scene: Scene, data: mujoco.MjData) -> None:
        held = data.qpos.copy()
        if all(scene.has_joint(j) for j in PLATFORM_JOINTS):  # the gimbal angles of the level platform
            level = mujoco.MjData(scene.model)
            level.qpos[:], level.mocap_pos[:], level.mocap_quat[:] = data.qpos, data.mocap_pos, data.mocap_quat
            set_platform_attitude(scene.model, level, (0.0, 0.0, 0.0))
            held = level.qpos
        self.reference = np.array([0.0 if j in GYRO_GIMBALS else held[a] for j, a in zip(self.joints, self.qadr)])

    def after_step(self, data: mujoco.MjData) -> None:
        running_peaks(data.qpos, self.qadr, self.reference, self.angle, data.actuator_force, self.torque)

    def summary(self) -> PeakFigures:
        return PeakFigures(
            angle_rad={j: float(v) for j, v in zip(self.joints, self.angle)},
            torque_nm={a: float(v) for a, v in zip(self.actuators, self.torque)},
        )


class GyroDrift:
    """Each rotor's spin axis in space: the angle between where it points at the start and at the end
    of the run, per minute (the figure a gyroscope's drift is specified by). The world frame travels with
    the vehicle at constant speed without turning, so it is inertial."""

    # A drift per minute from a shorter run extrapolates the nutation's wobble (194 Hz) more than 60-fold
    SHORTEST_S = 1.0

    def __init__(self, scene: Scene):
        m = scene.model
        s = scene.scenario
        self.moved_by_design = ""  # why the axes turn by design, where they do: then no drift is measured
        if s.control.mode != "none" and s.control.reference == "cone":
            self.moved_by_design = (
                "the platform is commanded along a cone (control.reference = 'cone'): the rotors' axes turn with it"
            )
        elif any(s.platform.initial_angles):
            self.moved_by_design = (
                "the platform starts away from its held attitude (platform.initial_angles): the rotors' axes "
                "turn with it as it returns"
            )
        self.names = [j for j in SPIN_JOINTS if scene.has_joint(j)]
        self.joints = [m.joint(j).id for j in self.names]
        self.start_axes: np.ndarray | None = None
        self.start_time = 0.0
        self.data: mujoco.MjData | None = None

    def start(self, scene: Scene, data: mujoco.MjData) -> None:
        mujoco.mj_kinematics(scene.model, data)
        self.start_axes, self.start_time, self.data = data.xaxis[self.joints].copy(), data.time, data

    def summary(self) -> GyroDriftFigures:
        d = self.data
        if self.start_axes is None or d is None or not self.joints or d.time <= self.start_time:
            return GyroDriftFigures(None, NO_ROTOR)
        if self.moved_by_design:
            return GyroDriftFigures(None, self.moved_by_design)
        if d.time - self.start_time < self.SHORTEST_S - 1e-9:
            return GyroDriftFigures(None, f"the run is shorter than {self.SHORTEST_S:g} s: the nutation's wobble, "
                                    "extrapolated to a minute, would read as drift")  # fmt: skip
        now = d.xaxis[self.joints]  # from the last step's kinematics
        cosines = np.clip((now * self.start_axes).sum(axis=1), -1.0, 1.0)
        angles = np.arctan2(np.linalg.norm(np.cross(self.start_axes, now), axis=1), cosines)
        minutes = (d.time - self.start_time) / 60.0
        return GyroDriftFigures({name.split("_")[0]: float(a / minutes) for name, a in zip(self.names, angles)})


class Progress:
    """A progress line on stderr every few seconds of wall time: rewritten in place on a terminal, one
    line each time otherwise (a log file)."""

    def __init__(self, duration: float, every_s: float = 2.0):
        self.duration, self.every_s = duration, every_s
        self.start_time = self.last = time.perf_counter()
        self.tty = on_terminal()
        self.shown = False

    def start(self, scene: Scene, data: mujoco.MjData) -> None:
        self.start_time = self.last = time.perf_counter()

    def after_step(self, data: mujoco.MjData) -> None:
        now = time.perf_counter()
        if now - self.last >= self.every_s:
            self.last = now
            rtf = data.time / max(now - self.start_time, 1e-9)
            line = (
                f"  t = {data.time:7.3f} / {self.duration:.3f} s ({100 * data.time / self.duration:3.0f} %), "
                f"{rtf:.2f}x real time"
            )
            print("\r" + line if self.tty else line, end="" if self.tty else "\n", file=sys.stderr, flush=True)
            self.shown = True

    def end(self) -> None:
        if self.tty and self.shown:
            print(file=sys.stderr, flush=True)  # leave the last progress line, end it


class Pacer:
    """Holds a run to ``rate`` simulated seconds per wall-clock second (1: real time), sleeping before a
    control period that would run ahead: what a live viewer needs to show the motion as it happens."""

    def __init__(self, rate: float):
        self.rate = rate
        self.start_wall: float | None = None
        self.start_sim = 0.0

    def before_step(self, data: mujoco.MjData) -> None:
        if self.start_wall is None:  # the clock starts with the first period, after every start-up hook
            self.start_wall, self.start_sim = time.perf_counter(), data.time
        ahead = (data.time - self.start_sim) / self.rate - (time.perf_counter() - self.start_wall)
        if ahead > 1e-3:  # (sleeps shorter than a millisecond overshoot by more than they wait)
            time.sleep(ahead)


class CallableController:
    """A plain function ``controller(model, data)`` as a component: sets ``d.ctrl`` each period, and
    joins its ``summary()`` to the run's when it has one."""

    def __init__(self, fn: Callable[[mujoco.MjModel, mujoco.MjData], None], model: mujoco.MjModel):
        self.fn, self.model = fn, model

    def before_step(self, data: mujoco.MjData) -> None:
        self.fn(self.model, data)

    def summary(self) -> Part | None:
        summary = getattr(self.fn, "summary", None)
        return summary() if summary is not None else None


class CallableObserver:
    """A plain function ``observe(scene, data)`` as a component, called each period before the step."""

    def __init__(self, fn: Callable[[Scene, mujoco.MjData], None], scene: Scene):
        self.fn, self.scene = fn, scene

    def before_step(self, data: mujoco.MjData) -> None:
        self.fn(self.scene, data)


# ---------------------------------------------------------------------------------------------------
# Compiled (gyromj.compiled): one call a period


@warm_up_with(lambda: (np.zeros(1), np.zeros(1, dtype=np.int64), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)))
@njit
def running_peaks(
    qpos: np.ndarray, qadr: np.ndarray, reference: np.ndarray, angle: np.ndarray, force: np.ndarray, torque: np.ndarray
) -> None:
    """angle = max(angle, |qpos[qadr] - reference|), torque = max(torque, |force|), element by element."""
    for i in range(qadr.shape[0]):
        angle[i] = max(angle[i], abs(qpos[qadr[i]] - reference[i]))
    for i in range(force.shape[0]):
        torque[i] = max(torque[i], abs(force[i]))
