"""The scene as Foxglove draws it: the body tree as transforms, and the visible geometry.

Rotor markers: at 2513 rad/s a rotor turns exactly 400 times a second, so sampled at 50, 100, 200 or
400 Hz its true angle looks frozen. Each rotor's marker therefore sits on an indicator frame turning at
1/``INDICATOR_RATIO`` of the rotor's speed (2 rev/s at n_g), which shows at any frame rate; the rotor's
own frame carries its true angle.

Mount elements (spatial tendons in the model, drawn by MuJoCo's viewer but not by Foxglove) are drawn
as coil springs, each on a frame at its lower end that points at its upper end. The coil keeps the
element's length at the operating point: the elements deflect by millimetres, which the drawing leaves
out, while their tilt follows the bodies.

The magnified twin: the platform's attitude is held within a milliradian, which no view shows at true
scale. A second tree (frames ``magnified_*``, geometry on ``/scene/magnified``) draws the platform, its
payload and the gyroscopes with every deviation scaled by a magnification (``DEFAULT_MAGNIFICATION``,
or the log's ``--magnify``; a label in the twin says which), each turn capped at ``MAGNIFIED_CAP_RAD``:
the platform's inertial deviation from its reference attitude (the twin's root, ``magnified``, holds the
reference attitude at the platform's position), and each gyro gimbal's angle from its null.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from foxglove import messages as fm
from gyromj.compiled import njit, warm_up_with
from gyromj.controllers.record import ControlRecord
from gyromj.model import Scene, sensor_slice
from gyromj.names import GYRO_GIMBALS, OPERATING_POINT
from gyromj.road import RoadProfile
from gyromj.rotations import quat_mul
from gyromj.signals import row_layout

INDICATOR_RATIO = 200
DEFAULT_MAGNIFICATION = 100.0  # 1 mrad shows as 0.1 rad
# A magnified turn is capped here: beyond it the twin would pass half a turn and wrap round (at x100, any
# error above 31 mrad), showing a large error as a small one the wrong way. A capped deviation keeps its
# direction and is labelled as capped; below the cap the view is proportional.
MAGNIFIED_CAP_RAD = 0.5
MAGNIFIED = "magnified"  # the twin's root frame; its frames are MAGNIFIED + "_" + body
# The bodies of the twin below the platform, each with its parent's pose and its gimbal joint (if any)
TWIN_BODIES = (
    "payload",
    "gyro1_outer_frame",
    "gyro1_inner_frame",
    "gyro1_rotor",
    "gyro2_outer_frame",
    "gyro2_inner_frame",
    "gyro2_rotor",
)
MOUNT_COIL_TURNS = 6
MOUNT_COIL_RADIUS = 0.035  # m, drawn


def timestamp(t_ns: int) -> fm.Timestamp:
    return fm.Timestamp(t_ns // 10**9, t_ns % 10**9)


def twin_name(body: str) -> str:
    return f"{MAGNIFIED}_{body}"


class Snapshot(NamedTuple):
    """The raw values of one instant that the transforms need, copied in the run loop."""

    time: float
    xpos: np.ndarray
    xquat: np.ndarray
    xmat: np.ndarray
    spin: list[float]  # rotor spin angles [rad]
    gimbals: list[float]  # the twin's gimbal joint angles [rad], in TransformTree.gimbal_adr order
    platform_quat: np.ndarray  # the platform's inertial attitude (its attitude sensor)
    reference: np.ndarray  # the reference [roll, pitch, yaw] [rad]
    mount_ends: np.ndarray  # (n mounts, 2, 3) world positions of each element's lower and upper end


def _scaled(quat: np.ndarray, scale: float) -> list[float]:
    """The rotation quat with its angle multiplied by scale (about the same axis)."""
    rv = np.zeros(3)
    mujoco.mju_quat2Vel(rv, quat, 1.0)
    out = np.array([1.0, 0.0, 0.0, 0.0])
    mujoco.mju_quatIntegrate(out, rv, scale)
    return out.tolist()


def mount_elements(m: mujoco.MjModel) -> list[tuple[str, int, int]]:
    """(name, lower site, upper site) of every mount element: the spatial tendons named *_mount_*."""
    out = []
    for i in range(m.ntendon):
        name = m.tendon(i).name
        if "_mount_" in name:
            adr = m.tendon_adr[i]
            out.append((name, int(m.wrap_objid[adr]), int(m.wrap_objid[adr + 1])))
    return out


class TransformTree:
    """Parent-relative poses of every body, the mount elements and the magnified twin, as
    ``foxglove.FrameTransforms``."""

    def __init__(self, scene: Scene, magnification: float = DEFAULT_MAGNIFICATION):
        m = scene.model
        self.scene = scene
        self.control = ControlRecord()  # the controller's record, once the run hands it (read_control)
        self.magnification = magnification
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
        self.mounts = [
            (name, self.names[m.site_bodyid[lower]], int(m.site_bodyid[lower]), lower, upper)
            for name, lower, upper in mount_elements(m)
        ]
        self.mount_sites = np.array([[lower, upper] for _, _, _, lower, upper in self.mounts], dtype=int)
        self.platform = m.body("platform").id
        self.attitude = sensor_slice(m, "platform_attitude")
        # The twin below the platform: each body's rest pose in its parent and its gimbal (a hinge joint,
        # locked in a fixed-base scene too) scaled about its axis.
        self.gimbal_adr = [int(m.joint(j).qposadr[0]) for j in GYRO_GIMBALS]
        self.twin = []
        for body in TWIN_BODIES:
            b = m.body(body)
            joint = next((j for j in GYRO_GIMBALS if m.joint(j).bodyid[0] == b.id), None)
            self.twin.append(
                (
                    twin_name(self.names[b.parentid[0]]),
                    twin_name(body),
                    b.pos.tolist(),
                    b.quat.copy(),
                    None if joint is None else GYRO_GIMBALS.index(joint),
                    None if joint is None else m.joint(joint).axis.copy(),
                )
            )

        # A snapshot as one row of numbers (record, unpack): time, xpos, xquat, xmat, the rotors' and the
        # gimbals' angles, the platform's attitude, the reference's angles, the mounts' ends.
        nbody = m.nbody
        self.q_index = np.array([a for _, _, a, _ in self.rotors] + self.gimbal_adr)
        self.sites = self.mount_sites.reshape(-1)
        self.picked = Picked(self.q_index.astype(np.int64), self.attitude.start, self.sites.astype(np.int64))
        sizes = {
            "time": 1,
            "xpos": 3 * nbody,
            "xquat": 4 * nbody,
            "xmat": 9 * nbody,
            "q": len(self.q_index),
            "attitude": 4,
            "reference": 3,
            "mount_ends": 3 * len(self.sites),
        }
        self.layout, self.width = row_layout(sizes)

    def read_control(self, record: ControlRecord) -> None:
        self.control = record

    def record(self, d: mujoco.MjData, rows: np.ndarray, i: int) -> None:
        """A snapshot's raw values into rows[i] (one compiled copy; the poses are computed later)."""
        poses = Poses(d.xpos, d.xquat, d.xmat, d.qpos, d.sensordata, d.site_xpos)
        transform_row(d.time, poses, self.picked, self.control.reference, rows, i)

    def unpack(self, row: np.ndarray) -> Snapshot:
        """The snapshot a recorded row holds."""
        sl, nbody, rotors = self.layout, len(self.names), len(self.rotors)
        q = row[sl["q"]].tolist()
        return Snapshot(
            float(row[0]),
            row[sl["xpos"]].reshape(nbody, 3),
            row[sl["xquat"]].reshape(nbody, 4),
            row[sl["xmat"]].reshape(nbody, 9),
            q[:rotors],
            q[rotors:],
            row[sl["attitude"]],
            row[sl["reference"]],
            row[sl["mount_ends"]].reshape(len(self.mounts), 2, 3),
        )

    def snapshot(self, d: mujoco.MjData) -> Snapshot:
        """The raw values the transforms need, copied."""
        rows = np.empty((1, self.width))
        self.record(d, rows, 0)
        return self.unpack(rows[0])

    def frames(self, snap: Snapshot) -> list[tuple[str, str, list[float], list[float]]]:
        """(parent, child, translation, quaternion [w, x, y, z]) for every frame of a snapshot."""
        xpos, xquat, xmat = snap.xpos, snap.xquat, snap.xmat
        pq = xquat[self.parents].copy()
        pq[:, 1:] *= -1  # conjugate = inverse for unit quaternions
        rel_q = quat_mul(pq, xquat[self.children]).tolist()
        delta = xpos[self.children] - xpos[self.parents]
        rel_p = np.einsum("nji,nj->ni", xmat[self.parents].reshape(-1, 3, 3), delta).tolist()
        out = [(self.names[p], self.names[c], rel_p[k], rel_q[k]) for k, (p, c) in enumerate(self.pairs)]
        for (name, parent, _, axis), angle in zip(self.rotors, snap.spin):
            out.append((parent, name, [0.0, 0.0, 0.0], _about(axis, angle / INDICATOR_RATIO)))
        out.append(("world", "road", [-self.speed * snap.time, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]))
        out += self._mount_frames(snap)
        out += self._twin_frames(snap)
        return out

    def _mount_frames(self, snap: Snapshot) -> list:
        out = []
        for (name, parent, body, _, _), (lower, upper) in zip(self.mounts, snap.mount_ends):
            rot = snap.xmat[body].reshape(3, 3)
            direction = rot.T @ (upper - lower)
            quat = np.zeros(4)
            mujoco.mju_quatZ2Vec(quat, direction)
            out.append((parent, name, (rot.T @ (lower - snap.xpos[body])).tolist(), quat.tolist()))
        return out

    def _twin_frames(self, snap: Snapshot) -> list:
        reference = np.zeros(4)
        roll, pitch, yaw = snap.reference
        mujoco.mju_euler2Quat(reference, np.array([yaw, pitch, roll]), "zyx")
        deviation = np.zeros(3)  # q_reference * quat(deviation) = q_platform
        mujoco.mju_subQuat(deviation, snap.platform_quat, reference)
        magnified = np.array([1.0, 0.0, 0.0, 0.0])
        angle = float(np.linalg.norm(deviation))
        scale = min(self.magnification, MAGNIFIED_CAP_RAD / angle) if angle > 0 else self.magnification
        mujoco.mju_quatIntegrate(magnified, deviation, scale)
        out = [
            ("world", MAGNIFIED, snap.xpos[self.platform].tolist(), reference.tolist()),
            (MAGNIFIED, twin_name("platform"), [0.0, 0.0, 0.0], magnified.tolist()),
        ]
        for parent, child, pos, rest, gimbal, axis in self.twin:
            if gimbal is None:
                out.append((parent, child, pos, rest.tolist()))
            else:
                angle = float(np.clip(self.magnification * snap.gimbals[gimbal], -MAGNIFIED_CAP_RAD, MAGNIFIED_CAP_RAD))
                turn = np.array(_about(axis, angle))
                out.append((parent, child, pos, quat_mul(rest[None], turn[None])[0].tolist()))
        for (name, parent, _, axis), angle in zip(self.rotors, snap.spin):
            out.append((twin_name(parent), twin_name(name), [0.0, 0.0, 0.0], _about(axis, angle / INDICATOR_RATIO)))
        return out

    def message(self, snap: Snapshot, t_ns: int) -> fm.FrameTransforms:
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


def _about(axis: np.ndarray, angle: float) -> list[float]:
    half = 0.5 * angle
    s = math.sin(half)
    return [math.cos(half), s * axis[0], s * axis[1], s * axis[2]]


def _pose(pos, quat) -> fm.Pose:
    return fm.Pose(
        position=fm.Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
        orientation=fm.Quaternion(w=float(quat[0]), x=float(quat[1]), y=float(quat[2]), z=float(quat[3])),
    )


def _body_geometry(
    m: mujoco.MjModel, bodies: set[int], frame_of, see_through: set[str] = frozenset()
) -> dict[str, dict[str, list]]:
    """{frame: {cubes, cylinders, spheres}} of the geoms of the given bodies; frame_of(geom name, body
    name) names the frame each is drawn on; the geoms named in see_through are drawn translucent."""
    per_frame: dict[str, dict[str, list]] = {}
    for g in range(m.ngeom):
        body = int(m.geom_bodyid[g])
        if body not in bodies:
            continue
        frame = frame_of(m.geom(g).name, m.body(body).name)
        pos, quat = m.geom_pos[g], m.geom_quat[g]
        r, gr, b, a = (float(c) for c in m.geom_rgba[g])
        if m.geom(g).name in see_through:
            a = min(a, 0.25)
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
    return per_frame


def _marker_frame(geom: str, body: str) -> str:
    return geom.replace("_rotor_marker", "_rotor_indicator") if geom.endswith("_rotor_marker") else body


def scene_update(scene: Scene, t_ns: int) -> fm.SceneUpdate:
    """The visible geometry (``/scene``): one frame-locked entity per body, the mount elements and the road."""
    m = scene.model
    stamp = timestamp(t_ns)
    per_frame = _body_geometry(m, set(range(1, m.nbody)), _marker_frame)  # body 0, the ground: the road's
    entities = [
        fm.SceneEntity(timestamp=stamp, frame_id=frame, id=frame, frame_locked=True, **prims)
        for frame, prims in per_frame.items()
    ]
    entities += _mount_entities(scene, stamp)
    entities.append(_road_entity(scene, stamp))
    return fm.SceneUpdate(entities=entities)


def magnified_scene_update(scene: Scene, t_ns: int, magnification: float = DEFAULT_MAGNIFICATION) -> fm.SceneUpdate:
    """The magnified twin's geometry (``/scene/magnified``): the platform, payload and gyroscopes on the
    ``magnified_*`` frames, the reference attitude as a translucent disc, and a label with the magnification."""
    m = scene.model
    stamp = timestamp(t_ns)
    bodies = {m.body(name).id for name in ("platform", *TWIN_BODIES)}
    per_frame = _body_geometry(
        m,
        bodies,
        lambda geom, body: twin_name(_marker_frame(geom, body)),
        see_through={"payload_box", *(f"gyro{i}_{part}_frame" for i in (1, 2) for part in ("outer", "inner"))},
    )  # the payload box would hide the gyroscopes, their frames the rotors' markers
    entities = [
        fm.SceneEntity(timestamp=stamp, frame_id=frame, id=frame, frame_locked=True, **prims)
        for frame, prims in per_frame.items()
    ]
    radius = 1.6 * float(np.max(np.abs(m.body_pos[list(bodies)]))) + 0.1  # beyond the gyroscopes
    disc = fm.CylinderPrimitive(
        pose=_pose([0.0, 0.0, -0.06], [1.0, 0.0, 0.0, 0.0]),
        size=fm.Vector3(x=2 * radius, y=2 * radius, z=0.004),
        bottom_scale=1.0,
        top_scale=1.0,
        color=fm.Color(r=0.3, g=0.55, b=0.9, a=0.25),
    )
    label = fm.TextPrimitive(
        pose=_pose([0.0, 0.0, -0.31], [1.0, 0.0, 0.0, 0.0]),  # below the disc and the deck, where they hide none of it
        billboard=True,
        font_size=15.0,
        scale_invariant=True,
        color=fm.Color(r=0.1, g=0.2, b=0.45, a=1.0),
        text=f"deviations x{magnification:g} (capped at {MAGNIFIED_CAP_RAD:g} rad)",
    )
    entities.append(
        fm.SceneEntity(
            timestamp=stamp, frame_id=MAGNIFIED, id=MAGNIFIED, frame_locked=True, cylinders=[disc], texts=[label]
        )
    )
    return fm.SceneUpdate(entities=entities)


def _mount_entities(scene: Scene, stamp: fm.Timestamp) -> list[fm.SceneEntity]:
    """Each mount element as a coil spring around a damper, on its frame (z along the element), with
    the element's length at the operating point."""
    m = scene.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.keyframe(OPERATING_POINT).id)
    mujoco.mj_kinematics(m, d)
    entities = []
    steps = 24 * MOUNT_COIL_TURNS
    for name, lower, upper in mount_elements(m):
        length = float(np.linalg.norm(d.site_xpos[upper] - d.site_xpos[lower]))
        tendon = m.tendon(name).id
        r, g, b, a = (float(c) for c in m.tendon_rgba[tendon])
        turn = np.linspace(0.0, 2 * math.pi * MOUNT_COIL_TURNS, steps + 1)
        z = np.linspace(0.0, length, steps + 1)
        coil = fm.LinePrimitive(
            type=fm.LinePrimitiveLineType.LineStrip,
            pose=_pose([0, 0, 0], [1, 0, 0, 0]),
            thickness=0.008,
            points=[
                fm.Point3(x=MOUNT_COIL_RADIUS * math.cos(u), y=MOUNT_COIL_RADIUS * math.sin(u), z=float(h))
                for u, h in zip(turn, z)
            ],
            color=fm.Color(r=r, g=g, b=b, a=a),
        )
        damper = fm.CylinderPrimitive(
            pose=_pose([0.0, 0.0, length / 2], [1, 0, 0, 0]),
            size=fm.Vector3(x=0.02, y=0.02, z=length),
            bottom_scale=1.0,
            top_scale=1.0,
            color=fm.Color(r=0.25, g=0.25, b=0.25, a=1.0),
        )
        entities.append(
            fm.SceneEntity(timestamp=stamp, frame_id=name, id=name, frame_locked=True, lines=[coil], cylinders=[damper])
        )
    return entities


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


# ---------------------------------------------------------------------------------------------------
# Compiled (gyromj.compiled): one call a period


class Poses(NamedTuple):
    """The arrays of an MjData a transform snapshot reads (views)."""

    xpos: np.ndarray
    xquat: np.ndarray
    xmat: np.ndarray
    qpos: np.ndarray
    sensordata: np.ndarray
    site_xpos: np.ndarray


class Picked(NamedTuple):
    """What a snapshot picks of them: qpos[q_index], the attitude quaternion at sensordata[attitude_at], and
    site_xpos[sites]."""

    q_index: np.ndarray
    attitude_at: int
    sites: np.ndarray


def _transform_example() -> tuple:
    poses = Poses(np.zeros((1, 3)), np.zeros((1, 4)), np.zeros((1, 9)), np.zeros(1), np.eye(1, 8)[0], np.zeros((1, 3)))
    picked = Picked(np.zeros(1, dtype=np.int64), 0, np.zeros(1, dtype=np.int64))
    return 0.0, poses, picked, np.zeros(3), np.zeros((1, 28)), 0


@warm_up_with(_transform_example)
@njit
def transform_row(t: float, poses: Poses, picked: Picked, reference: np.ndarray, rows: np.ndarray, i: int) -> None:
    """TransformTree's rows[i]: t, every body's xpos, xquat and xmat, qpos[q_index], the attitude quaternion
    sensordata[attitude_at:attitude_at + 4], reference[:3], then site_xpos[sites]."""
    xpos, xquat, xmat, qpos, sd, site_xpos = poses
    q_index, attitude_at, sites = picked
    n = 0
    rows[i, n] = t
    n += 1
    for source in (xpos, xquat, xmat):
        for b in range(source.shape[0]):
            for k in range(source.shape[1]):
                rows[i, n] = source[b, k]
                n += 1
    for a in q_index:
        rows[i, n] = qpos[a]
        n += 1
    for k in range(4):
        rows[i, n] = sd[attitude_at + k]
        n += 1
    for k in range(3):
        rows[i, n] = reference[k]
        n += 1
    for site in sites:
        for k in range(3):
            rows[i, n] = site_xpos[site, k]
            n += 1
