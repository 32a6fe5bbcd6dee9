"""The scene as Foxglove draws it: the body tree as transforms, and the visible geometry.

Rotor markers: at 2513 rad/s a rotor turns exactly 400 times a second, so sampled at 50, 100, 200 or
400 Hz its true angle looks frozen. Each rotor's marker therefore sits on an indicator frame turning at
1/``INDICATOR_RATIO`` of the rotor's speed (2 rev/s at n_g), which shows at any frame rate; the rotor's
own frame carries its true angle.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from foxglove import messages as fm
from gyromj.model import Scene
from gyromj.road import RoadProfile
from gyromj.rotations import quat_mul

INDICATOR_RATIO = 200


def timestamp(t_ns: int) -> fm.Timestamp:
    return fm.Timestamp(t_ns // 10**9, t_ns % 10**9)


class TransformTree:
    """Parent-relative poses of every body, as ``foxglove.FrameTransforms``."""

    def __init__(self, scene: Scene):
        m = scene.model
        self.children = np.arange(1, m.nbody)
        self.parents = m.body_parentid[1:].copy()
        self.pairs = list(zip(self.parents.tolist(), self.children.tolist()))
        self.names = [m.body(i).name for i in range(m.nbody)]
        self.speed = scene.scenario.vehicle.speed
        self.rotors = []
        for i, axis in ((1, np.array([1.0, 0, 0])), (2, np.array([0, 1.0, 0]))):
            rotor = m.body(f"gyro{i}_rotor")
            self.rotors.append(
                (
                    f"gyro{i}_rotor_indicator",
                    self.names[rotor.parentid[0]],
                    int(m.joint(f"gyro{i}_spin").qposadr[0]),
                    axis,
                )
            )

    def snapshot(self, d: mujoco.MjData) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, list[float]]:
        """The raw values the transforms need, copied (cheap; the poses are computed later)."""
        return (d.time, d.xpos.copy(), d.xquat.copy(), d.xmat.copy(), [float(d.qpos[a]) for _, _, a, _ in self.rotors])

    def frames(self, snap) -> list[tuple[str, str, list[float], list[float]]]:
        """(parent, child, translation, quaternion [w, x, y, z]) for every frame of a snapshot."""
        t, xpos, xquat, xmat, spin = snap
        pq = xquat[self.parents].copy()
        pq[:, 1:] *= -1  # conjugate = inverse for unit quaternions
        rel_q = quat_mul(pq, xquat[self.children]).tolist()
        delta = xpos[self.children] - xpos[self.parents]
        rel_p = np.einsum("nji,nj->ni", xmat[self.parents].reshape(-1, 3, 3), delta).tolist()
        out = [(self.names[p], self.names[c], rel_p[k], rel_q[k]) for k, (p, c) in enumerate(self.pairs)]
        for (name, parent, _, axis), angle in zip(self.rotors, spin):
            half = 0.5 * angle / INDICATOR_RATIO
            c, s = math.cos(half), math.sin(half)
            out.append((parent, name, [0.0, 0.0, 0.0], [c, s * axis[0], s * axis[1], s * axis[2]]))
        out.append(("world", "road", [-self.speed * t, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]))
        return out

    def message(self, snap, t_ns: int) -> fm.FrameTransforms:
        stamp = timestamp(t_ns)
        return fm.FrameTransforms(
            transforms=[
                fm.FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=parent,
                    child_frame_id=child,
                    translation=fm.Vector3(x=p[0], y=p[1], z=p[2]),
                    rotation=fm.Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]),
                )
                for parent, child, p, q in self.frames(snap)
            ]
        )


def _pose(pos, quat) -> fm.Pose:
    return fm.Pose(
        position=fm.Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
        orientation=fm.Quaternion(w=float(quat[0]), x=float(quat[1]), y=float(quat[2]), z=float(quat[3])),
    )


def scene_update(scene: Scene, t_ns: int) -> fm.SceneUpdate:
    """The visible geometry, one frame-locked entity per body, plus the road."""
    m = scene.model
    stamp = timestamp(t_ns)
    per_frame: dict[str, dict[str, list]] = {}
    for g in range(m.ngeom):
        body = int(m.geom_bodyid[g])
        name = m.geom(g).name
        if body == 0:
            continue  # the ground: drawn on the road frame below
        frame = m.body(body).name
        pos, quat = m.geom_pos[g], m.geom_quat[g]
        if name.endswith("_rotor_marker"):
            frame = name.replace("_rotor_marker", "_rotor_indicator")
        r, gr, b, a = (float(c) for c in m.geom_rgba[g])
        color = fm.Color(r=r, g=gr, b=b, a=a)
        size = m.geom_size[g]
        prims = per_frame.setdefault(frame, {"cubes": [], "cylinders": [], "spheres": []})
        kind = m.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            prims["cubes"].append(
                fm.CubePrimitive(
                    pose=_pose(pos, quat), size=fm.Vector3(x=2 * size[0], y=2 * size[1], z=2 * size[2]), color=color
                )
            )
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            prims["cylinders"].append(
                fm.CylinderPrimitive(
                    pose=_pose(pos, quat),
                    size=fm.Vector3(x=2 * size[0], y=2 * size[0], z=2 * size[1]),
                    bottom_scale=1.0,
                    top_scale=1.0,
                    color=color,
                )
            )
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            d = 2 * size[0]
            prims["spheres"].append(
                fm.SpherePrimitive(pose=_pose(pos, quat), size=fm.Vector3(x=d, y=d, z=d), color=color)
            )
    entities = [
        fm.SceneEntity(timestamp=stamp, frame_id=frame, id=frame, frame_locked=True, **prims)
        for frame, prims in per_frame.items()
    ]
    entities.append(_road_entity(scene, stamp))
    return fm.SceneUpdate(entities=entities)


def _road_entity(scene: Scene, stamp: fm.Timestamp) -> fm.SceneEntity:
    """The road in its own frame: ground, both tracks' profiles and a marking every 2 m."""
    s = scene.scenario
    # the road ahead of the run, at most 2 km of it (one period of the random profile): the scene message
    # must not grow with the run's length
    length = min(max(200.0, s.vehicle.speed * s.duration + 50.0), 2000.0)
    profile = RoadProfile.of(s)
    x = np.arange(-20.0, length, 0.05)
    identity = _pose([0, 0, 0], [1, 0, 0, 0])
    lines = []
    for side in (1.0, -1.0):
        z = profile.height(x, np.full_like(x, side))
        y = side * s.vehicle.track / 2
        lines.append(
            fm.LinePrimitive(
                type=fm.LinePrimitiveLineType.LineStrip,
                pose=identity,
                thickness=0.12,
                points=[fm.Point3(x=float(a), y=y, z=float(b) + 0.005) for a, b in zip(x, z)],
                color=fm.Color(r=0.2, g=0.2, b=0.2, a=1.0),
            )
        )
    marks = []
    for a in np.arange(-20.0, length, 2.0):
        marks += [fm.Point3(x=float(a), y=-2.5, z=0.002), fm.Point3(x=float(a), y=2.5, z=0.002)]
    lines.append(
        fm.LinePrimitive(
            type=fm.LinePrimitiveLineType.LineList,
            pose=identity,
            thickness=0.03,
            points=marks,
            color=fm.Color(r=0.9, g=0.9, b=0.85, a=1.0),
        )
    )
    ground = fm.CubePrimitive(
        pose=_pose([length / 2 - 10.0, 0, -0.01], [1, 0, 0, 0]),
        size=fm.Vector3(x=length + 20.0, y=8.0, z=0.02),
        color=fm.Color(r=0.42, g=0.39, b=0.33, a=1.0),
    )
    return fm.SceneEntity(timestamp=stamp, frame_id="road", id="road", frame_locked=True, cubes=[ground], lines=lines)
