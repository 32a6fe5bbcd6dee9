"""MCAP logs of a run that open well in Foxglove: 3D view of the mechanism, typed signal channels.

Written with foxglove-sdk (zstd chunks, full index and statistics), streamed as the run goes, flushed
at every whole simulated second so that a killed process loses at most one second. One clock: every
``log_time``, ``publish_time`` and message ``timestamp`` is ``EPOCH_NS`` plus the simulated time.

Topics:

* ``/tf`` (``foxglove.FrameTransforms``): the whole body tree, world -> vehicle -> pedestal -> gimbal
  frames -> platform -> gyro gimbals -> rotors, pedestal -> turret -> turret platform -> rails ->
  missiles, plus ``road`` (the road sliding under the vehicle) and one ``gyroN_rotor_indicator`` per rotor;
* ``/scene`` (``foxglove.SceneUpdate``): the visible geometry, frame-locked, sent once;
* ``/platform/state`` (inertial attitude and rate, with ``error``, ``reference`` and ``gimbal``
  sub-objects), ``/gyros/state``, ``/motors/torque``, ``/launcher/state``: JSON with titled JSON
  Schemas (``gyromj.PlatformState`` ...), see :mod:`gyromj.signals`.

Rotor markers: at 2513 rad/s a rotor turns exactly 400 times a second, so sampled at 50, 100, 200 or
400 Hz its true angle looks frozen. Each rotor's marker therefore sits on an indicator frame turning at
1/``INDICATOR_RATIO`` of the rotor's speed (2 rev/s at n_g), which shows at any frame rate; the rotor's
own frame carries its true angle.
"""

from __future__ import annotations

import json
import math
import os
import platform as host
import subprocess
import time
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import orjson
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.mcap import MCAPWriteOptions

import foxglove
from foxglove import messages as fm
from gyromj.model import CORNERS, Scene, quiet_empty_prefix
from gyromj.road import RoadProfile
from gyromj.signals import TOPIC_SCHEMAS, Signals, json_schema

EPOCH_NS = 1_262_304_000 * 10**9  # 2010-01-01T00:00:00Z (the paper's year): log time = EPOCH_NS + sim time
INDICATOR_RATIO = 200
DEFAULT_TF_RATE_HZ = 50.0
METADATA_RUN = "gyromj.run"
METADATA_PARAMETERS = "gyromj.parameters"
METADATA_SUMMARY = "gyromj.summary"
ATTACHMENT_SCENARIO = "scenario.toml"
ATTACHMENT_SCENE = "scene.xml"


class LogPathError(ValueError):
    """The output path cannot be used (missing folder, not writable, or an existing file)."""


def sim_ns(t: float) -> int:
    return EPOCH_NS + int(round(t * 1e9))


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 10**9, "nsec": t_ns % 10**9}


def _timestamp(t_ns: int) -> fm.Timestamp:
    return fm.Timestamp(t_ns // 10**9, t_ns % 10**9)


def default_log_path(scenario_name: str, folder: Path = Path("runs")) -> Path:
    """A new, unique file under ``runs/`` named after the scenario and the wall-clock time."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{scenario_name}-{time.strftime('%Y%m%d-%H%M%S')}"
    path = folder / f"{stem}.mcap"
    n = 1
    while path.exists():
        path = folder / f"{stem}-{n}.mcap"
        n += 1
    return path


def check_output_path(path: Path, force: bool) -> None:
    """Refuse a path in a missing folder, an unwritable folder, or an existing file without force."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        raise LogPathError(f"--out {path}: the folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise LogPathError(f"--out {path}: {str(parent)!r} is not a folder")
    if path.is_dir():
        raise LogPathError(f"--out {path}: is a folder, not a file")
    if not os.access(parent, os.W_OK):
        raise LogPathError(f"--out {path}: the folder {str(parent)!r} is not writable")
    if path.exists() and not force:
        raise LogPathError(f"--out {path}: the file exists; pass --force to overwrite it")


def git_commit() -> str:
    """The commit of the package's source tree when it is a git checkout, else 'unknown'."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=1,
    )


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

    def frames(self, d: mujoco.MjData) -> list[tuple[str, str, list[float], list[float]]]:
        """(parent, child, translation, quaternion [w, x, y, z]) for every frame."""
        xpos, xquat = d.xpos, d.xquat
        pq = xquat[self.parents].copy()
        pq[:, 1:] *= -1  # conjugate = inverse for unit quaternions
        rel_q = _quat_mul(pq, xquat[self.children]).tolist()
        delta = xpos[self.children] - xpos[self.parents]
        rel_p = np.einsum("nji,nj->ni", d.xmat[self.parents].reshape(-1, 3, 3), delta).tolist()
        out = [(self.names[p], self.names[c], rel_p[k], rel_q[k]) for k, (p, c) in enumerate(self.pairs)]
        for name, parent, qadr, axis in self.rotors:
            half = 0.5 * float(d.qpos[qadr]) / INDICATOR_RATIO
            c, s = math.cos(half), math.sin(half)
            out.append((parent, name, [0.0, 0.0, 0.0], [c, s * axis[0], s * axis[1], s * axis[2]]))
        out.append(("world", "road", [-self.speed * d.time, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]))
        return out

    def message(self, d: mujoco.MjData, t_ns: int) -> fm.FrameTransforms:
        stamp = _timestamp(t_ns)
        return fm.FrameTransforms(
            transforms=[
                fm.FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=parent,
                    child_frame_id=child,
                    translation=fm.Vector3(x=p[0], y=p[1], z=p[2]),
                    rotation=fm.Quaternion(w=q[0], x=q[1], y=q[2], z=q[3]),
                )
                for parent, child, p, q in self.frames(d)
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
    stamp = _timestamp(t_ns)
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
    length = max(200.0, s.vehicle.speed * s.duration + 50.0)
    profile = RoadProfile(s.road, front_axle_x=s.vehicle.wheelbase / 2)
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


class McapLog:
    """An observer of the run loop that streams the run into an MCAP file (and, with live, to Foxglove).

    signal_every / tf_every: log the signals / transforms every that many control periods.
    """

    def __init__(
        self,
        scene: Scene,
        path: Path,
        *,
        scenario_source: str,
        signal_every: int = 1,
        tf_every: int | None = None,
        force: bool = False,
        live: bool = False,
        live_port: int = 8765,
    ):
        check_output_path(path, force)
        self.scene = scene
        self.path = path
        # Never a half-written file over an existing log: write beside it, replace it on close.
        self.writing = path.with_name(path.name + ".partial") if path.exists() else path
        ctrl_hz = 1.0 / scene.scenario.sim.ctrl_dt
        self.signal_every = signal_every
        self.tf_every = tf_every if tf_every is not None else max(1, round(ctrl_hz / DEFAULT_TF_RATE_HZ))
        self.context = foxglove.Context()
        self.writer = foxglove.open_mcap(
            str(self.writing),
            allow_overwrite=True,
            context=self.context,
            writer_options=MCAPWriteOptions(compression_threads=0),
        )
        self.server = None
        if live:
            self.server = foxglove.start_server(name="gyromj", host="127.0.0.1", port=live_port, context=self.context)
        self.signals = Signals(scene)
        self.tree = TransformTree(scene)
        self.tf = FrameTransformsChannel("/tf", context=self.context)
        self.scene_channel = SceneUpdateChannel("/scene", context=self.context)
        data = scene.make_data()
        example = self.signals.sample(data)
        self.channels = {
            topic: foxglove.Channel(
                topic,
                schema=json_schema(TOPIC_SCHEMAS[topic], {"timestamp": {"sec": 0, "nsec": 0}, **body}),
                context=self.context,
            )
            for topic, body in example.items()
        }
        self.count = 0
        self.next_flush = 1.0
        self.last_time = 0.0
        self.closed = False
        self._write_header(scenario_source)
        self.scene_channel.log(scene_update(scene, sim_ns(0.0)), log_time=sim_ns(0.0))

    def _write_header(self, scenario_source: str) -> None:
        s = self.scene.scenario
        self.writer.write_metadata(
            METADATA_RUN,
            {
                "scenario": s.name,
                "seed": str(s.seed),
                "gyromj_version": importlib_metadata.version("gyromj"),
                "mujoco_version": mujoco.__version__,
                "foxglove_sdk_version": importlib_metadata.version("foxglove-sdk"),
                "git_commit": git_commit(),
                "python": host.python_version(),
                "epoch_ns": str(EPOCH_NS),
                "sim_timestep_s": repr(s.sim.timestep),
                "ctrl_dt_s": repr(s.sim.ctrl_dt),
                "signal_rate_hz": repr(1.0 / (s.sim.ctrl_dt * self.signal_every)),
                "tf_rate_hz": repr(1.0 / (s.sim.ctrl_dt * self.tf_every)),
            },
        )
        self.writer.write_metadata(METADATA_PARAMETERS, {k: json.dumps(v) for k, v in s.flat().items()})
        t0 = sim_ns(0.0)
        self.writer.attach(
            log_time=t0,
            create_time=t0,
            name=ATTACHMENT_SCENARIO,
            media_type="application/toml",
            data=scenario_source.encode(),
        )
        with quiet_empty_prefix():
            scene_xml = self.scene.spec.to_xml()
        self.writer.attach(
            log_time=t0, create_time=t0, name=ATTACHMENT_SCENE, media_type="application/xml", data=scene_xml.encode()
        )

    def __call__(self, scene: Scene, d: mujoco.MjData) -> None:
        t = d.time
        t_ns = sim_ns(t)
        if t >= self.next_flush - 1e-9:  # end the chunk at every whole second: a kill loses at most one
            self.writer.flush()
            self.next_flush = math.floor(t + 1e-9) + 1.0
        if self.count % self.signal_every == 0:
            stamp = _stamp(t_ns)
            for topic, body in self.signals.sample(d).items():
                body["timestamp"] = stamp
                self.channels[topic].log(orjson.dumps(body), log_time=t_ns)
        if self.count % self.tf_every == 0:
            self.tf.log(self.tree.message(d, t_ns), log_time=t_ns)
        self.count += 1
        self.last_time = t

    def close(self, summary: dict[str, Any] | None = None) -> None:
        if self.closed:
            return
        self.closed = True
        if summary is not None:
            self.writer.write_metadata(METADATA_SUMMARY, {k: json.dumps(v) for k, v in summary.items()})
        self.writer.close()
        if self.server is not None:
            self.server.stop()
        if self.writing != self.path:
            os.replace(self.writing, self.path)


__all__ = ["McapLog", "LogPathError", "default_log_path", "check_output_path", "EPOCH_NS", "sim_ns", "CORNERS"]
