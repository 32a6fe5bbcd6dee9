"""The salvo: soft launch of the four missiles from their rails (paper §3, docs/sources.md §5).

Each missile rides its rail on a slide joint and is held at the rear by its latch, a joint equality.
At its launch time (``missiles.first_launch`` + k ``launch_interval``, in ``launch_order``) the latch is
released (``d.eq_active``) and a thrust acts on the missile alone, along its rail, as an applied force on
the missile body: F(t) rises linearly over ``thrust_rise_time`` and ends at ``burn_time``. While it is
on the rail, the engine carries its mass, inertia and the rail's reaction into the turret through the
slide joint; the rail's Coulomb friction mu N is the joint's friction loss, with N the rail's normal
force measured from the engine's interaction force (``cfrc_int``) once per control period. An optional
exhaust force (``blast_fraction`` of the thrust, for ``blast_duration``) pushes the rail guide backwards
at the missile's position.

When its rear has travelled ``rail_length`` the missile has left the rail and exerts no force on the
launcher any more: its mass and inertia in the model become 1e-9 of their values (the turret's mass
steps down by the missile's, as in the paper's launcher model) and its latch holds the massless remnant
where it left. This keeps one compiled model, so every address the controller and the logs hold stays
valid; the model's masses are restored when the run ends (``close``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from gyromj.model import Scene
from gyromj.names import MISSILES
from gyromj.summary import Part

REMNANT = 1e-9  # mass fraction left in the model once a missile has gone


@dataclass
class Launch:
    """One missile's launch: what was scheduled and what the run measured."""

    missile: str
    release_time: float
    exit_time: float | None = None
    exit_speed: float | None = None  # along the rail, relative to the rail [m/s]
    thrust_impulse: float = 0.0  # thrust integrated while on the rail [N s]
    state: str = "latched"  # latched, on_rail, gone

    def figures(self) -> LaunchFigures:
        return LaunchFigures(
            self.missile, self.release_time, self.state, self.exit_time, self.exit_speed, self.thrust_impulse
        )


@dataclass(frozen=True)
class LaunchFigures:
    """One missile's launch as the run measured it. release_time_s: scheduled release of the latch [s];
    state: latched (not fired: the run ended first), on_rail (fired, still on the rail at the end) or
    gone (left the rail); exit_time_s [s] and exit_speed_m_s (along the rail, relative to it [m/s]) once
    gone, else None; thrust_impulse_n_s: thrust integrated while on the rail [N s]."""

    missile: str
    release_time_s: float
    state: str
    exit_time_s: float | None
    exit_speed_m_s: float | None
    thrust_impulse_n_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "missile": self.missile,
            "release_time_s": self.release_time_s,
            "state": self.state,
            "exit_time_s": self.exit_time_s,
            "exit_speed_m_s": self.exit_speed_m_s,
            "thrust_impulse_n_s": self.thrust_impulse_n_s,
        }


@dataclass(frozen=True)
class SalvoFigures(Part):
    """The salvo's launches, in firing order."""

    launches: tuple[LaunchFigures, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"launches": [launch.to_dict() for launch in self.launches]}


class Salvo:
    """Fires the scenario's salvo; called once per control period, before the controller."""

    def __init__(self, scene: Scene):
        s = scene.scenario
        self.ms = s.missiles
        self.model = m = scene.model
        self.dt = s.sim.ctrl_dt
        self.launches = [Launch(f"missile_{k}", t) for t, k in zip(s.launch_times, self.ms.launch_order)]
        self.body = {n: m.body(n).id for n in MISSILES}
        self.dof = {n: int(m.joint(f"{n}_rail").dofadr[0]) for n in MISSILES}
        self.qadr = {n: int(m.joint(f"{n}_rail").qposadr[0]) for n in MISSILES}
        self.latch = {n: m.equality(f"{n}_latch").id for n in MISSILES}
        self.rail_guide = m.body("rail_guide").id
        self.idle_until = -math.inf  # before_step does nothing before this time (set as it goes)
        self.saved = {
            "body_mass": m.body_mass.copy(),
            "body_inertia": m.body_inertia.copy(),
            "body_subtreemass": m.body_subtreemass.copy(),
            "dof_frictionloss": m.dof_frictionloss.copy(),
            "eq_data": m.eq_data.copy(),
        }

    def thrust(self, since_release: float) -> float:
        """Thrust [N] at a time since the latch release."""
        ms = self.ms
        if since_release < 0 or since_release >= ms.burn_time:
            return 0.0
        if ms.thrust_rise_time > 0 and since_release < ms.thrust_rise_time:
            return ms.thrust * since_release / ms.thrust_rise_time
        return ms.thrust

    def before_step(self, d: mujoco.MjData) -> None:
        if d.time < self.idle_until:  # nothing on a rail, no blast, no latch due: nothing to do
            return
        m, ms = self.model, self.ms
        for launch in self.launches:
            name = launch.missile
            body = self.body[name]
            if launch.state == "latched" and d.time >= launch.release_time - 1e-9:
                d.eq_active[self.latch[name]] = 0
                launch.state = "on_rail"
            if launch.state != "on_rail":
                continue
            if d.qpos[self.qadr[name]] >= ms.rail_length:
                self._leave(d, launch)
                continue
            axis = d.xmat[body].reshape(3, 3)[:, 0]  # the rail's direction (the slide joint's axis)
            since = d.time - launch.release_time
            # the force is held over the control period: take the thrust at its middle
            force = self.thrust(since + 0.5 * self.dt)
            d.xfrc_applied[body, :3] = force * axis
            launch.thrust_impulse += force * self.dt
            interaction = d.cfrc_int[body, 3:]  # force of the rail guide on the missile (world axes)
            normal = interaction - (interaction @ axis) * axis
            m.dof_frictionloss[self.dof[name]] = ms.rail_friction * float(np.linalg.norm(normal))
        if not self._blast(d) and all(launch.state != "on_rail" for launch in self.launches):
            # until the next latch is due (the release test's own numbers), nothing changes; the blast's
            # windows, once passed, stay passed
            self.idle_until = min(
                (lh.release_time - 1e-9 for lh in self.launches if lh.state == "latched"), default=math.inf
            )

    def _blast(self, d: mujoco.MjData) -> bool:
        """The blasts of the launches in their blast window on the rail guide; whether there was one."""
        ms = self.ms
        d.xfrc_applied[self.rail_guide] = 0.0
        if ms.blast_fraction <= 0:
            return False
        blasting = False
        for launch in self.launches:
            since = d.time - launch.release_time
            if launch.state == "latched" or not 0 <= since < ms.blast_duration:
                continue
            blasting = True
            body = self.body[launch.missile]
            axis = d.xmat[body].reshape(3, 3)[:, 0]
            force = -ms.blast_fraction * self.thrust(since + 0.5 * self.dt) * axis
            # at the rail's rear end, where the missile sat: as force and torque at the guide's CoM
            rear = d.xpos[body] - d.qpos[self.qadr[launch.missile]] * axis
            arm = rear - d.xipos[self.rail_guide]
            d.xfrc_applied[self.rail_guide, :3] += force
            d.xfrc_applied[self.rail_guide, 3:] += np.cross(arm, force)
        return blasting

    def _leave(self, d: mujoco.MjData, launch: Launch) -> None:
        name = launch.missile
        launch.state = "gone"
        launch.exit_time = float(d.time)
        launch.exit_speed = float(d.qvel[self.dof[name]])
        depart(self.model, d, name)

    def end(self) -> None:
        """Restore the model (masses, friction, latch positions) for the next run of this scene."""
        for key, value in self.saved.items():
            getattr(self.model, key)[:] = value

    def summary(self) -> SalvoFigures:
        return SalvoFigures(tuple(launch.figures() for launch in self.launches))


def depart(m: mujoco.MjModel, d: mujoco.MjData, missile: str) -> None:
    """The missile has left its rail: what stays of it in the model is a massless remnant (REMNANT of
    its mass and inertia) latched where it is, with no force or friction on it. Changes m and d."""
    body, joint = m.body(missile).id, m.joint(f"{missile}_rail")
    dof, latch = int(joint.dofadr[0]), m.equality(f"{missile}_latch").id
    d.xfrc_applied[body] = 0.0
    m.dof_frictionloss[dof] = 0.0
    lost = m.body_mass[body] * (1.0 - REMNANT)
    m.body_mass[body] *= REMNANT
    m.body_inertia[body] *= REMNANT
    b = body
    while b > 0:  # the subtree masses above it (the engine computes them at compile time)
        m.body_subtreemass[b] -= lost
        b = m.body_parentid[b]
    m.body_subtreemass[0] -= lost
    m.eq_data[latch, 0] = d.qpos[joint.qposadr[0]]
    d.eq_active[latch] = 1
