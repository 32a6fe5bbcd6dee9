"""MCAP logs of a run that open well in Foxglove: 3D view of the mechanism, typed signal channels.

Written with foxglove-sdk (zstd chunks, full index and statistics), streamed as the run goes by a
writer process, the chunk ended every half simulated second so that a killed process loses less than
one second. One clock: every
``log_time``, ``publish_time`` and message ``timestamp`` is ``EPOCH_NS`` plus the simulated time.

Topics:

* ``/tf`` (``foxglove.FrameTransforms``): the whole body tree, world -> vehicle -> pedestal -> gimbal
  frames -> platform -> gyro gimbals -> rotors, pedestal -> turret -> turret platform -> rails ->
  missiles, plus ``road`` (the road sliding under the vehicle) and one ``gyroN_rotor_indicator`` per rotor;
* ``/scene`` (``foxglove.SceneUpdate``): the visible geometry, frame-locked, sent once;
* ``/platform/state`` (inertial attitude and rate, with ``error``, ``reference`` and ``gimbal``
  sub-messages), ``/gyros/state``, ``/motors/torque``, ``/launcher/state``: protobuf messages
  ``gyromj.PlatformState`` ... of doubles (field trees in :mod:`gyromj.signals`, encoded a block at a
  time by :mod:`gyromj.protolayout`).

Rotor markers: at 2513 rad/s a rotor turns exactly 400 times a second, so sampled at 50, 100, 200 or
400 Hz its true angle looks frozen. Each rotor's marker therefore sits on an indicator frame turning at
1/``INDICATOR_RATIO`` of the rotor's speed (2 rev/s at n_g), which shows at any frame rate; the rotor's
own frame carries its true angle.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import platform as host
import signal
import subprocess
import time
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.mcap import MCAPWriteOptions

import foxglove
from foxglove import messages as fm
from gyromj.model import Scene, quiet_empty_prefix
from gyromj.protolayout import MessageLayout, file_descriptor_set, timestamp_field
from gyromj.road import RoadProfile
from gyromj.signals import TOPICS, Signals

EPOCH_NS = 1_262_304_000 * 10**9  # 2010-01-01T00:00:00Z (the paper's year): log time = EPOCH_NS + sim time
INDICATOR_RATIO = 200
DEFAULT_TF_RATE_HZ = 50.0
# Chunks end every FLUSH_EVERY_S of simulated time; with the writer's lag (about a block of BLOCK_ROWS
# samples in the pipe and one being filled, 0.1 s at the default 1 kHz), a killed run loses less than
# one simulated second.
FLUSH_EVERY_S = 0.5
BLOCK_ROWS = 50
BLOCK_TF = 50
METADATA_RUN = "gyromj.run"
METADATA_PARAMETERS = "gyromj.parameters"
METADATA_SUMMARY = "gyromj.summary"
ATTACHMENT_SCENARIO = "scenario.toml"
ATTACHMENT_SCENE = "scene.xml"


class LogPathError(ValueError):
    """The output path cannot be used (missing folder, not writable, or an existing file)."""


def sim_ns(t: float) -> int:
    return EPOCH_NS + int(round(t * 1e9))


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

    def snapshot(self, d: mujoco.MjData) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, list[float]]:
        """The raw values the transforms need, copied (cheap; the poses are computed later)."""
        return (d.time, d.xpos.copy(), d.xquat.copy(), d.xmat.copy(), [float(d.qpos[a]) for _, _, a, _ in self.rotors])

    def frames(self, snap) -> list[tuple[str, str, list[float], list[float]]]:
        """(parent, child, translation, quaternion [w, x, y, z]) for every frame of a snapshot."""
        t, xpos, xquat, xmat, spin = snap
        pq = xquat[self.parents].copy()
        pq[:, 1:] *= -1  # conjugate = inverse for unit quaternions
        rel_q = _quat_mul(pq, xquat[self.children]).tolist()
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


class _Writer:
    """Owns the MCAP file (and the live server): runs in the writer process, encodes and writes blocks."""

    def __init__(self, setup: dict[str, Any]):
        scene = Scene(scenario=setup["scenario"], spec=None, model=setup["model"])  # type: ignore[arg-type]
        self.signal_every, self.tf_every = setup["signal_every"], setup["tf_every"]
        self.context = foxglove.Context()
        self.writer = foxglove.open_mcap(
            setup["path"],
            allow_overwrite=True,
            context=self.context,
            writer_options=MCAPWriteOptions(compression_threads=0),
        )
        self.server = None
        if setup["live"]:
            self.server = foxglove.start_server(
                name="gyromj", host="127.0.0.1", port=setup["live_port"], context=self.context
            )
        self.signals = Signals(scene)
        self.tree = TransformTree(scene)
        self.tf = FrameTransformsChannel("/tf", context=self.context)
        scene_channel = SceneUpdateChannel("/scene", context=self.context)
        self.layouts = {topic: MessageLayout(name, tree) for topic, (name, tree) in TOPICS.items()}
        schema_data = file_descriptor_set(list(self.layouts.values()))
        self.channels = {
            topic: foxglove.Channel(
                topic,
                schema=foxglove.Schema(name=layout.full_name, encoding="protobuf", data=schema_data),
                message_encoding="protobuf",
                context=self.context,
            )
            for topic, layout in self.layouts.items()
        }
        self.next_flush = FLUSH_EVERY_S
        for name, record in setup["metadata"].items():
            self.writer.write_metadata(name, record)
        t0 = sim_ns(0.0)
        for name, media_type, data in setup["attachments"]:
            self.writer.attach(log_time=t0, create_time=t0, name=name, media_type=media_type, data=data)
        scene_channel.log(scene_update(scene, t0), log_time=t0)

    def write_block(self, rows: np.ndarray, snaps: list) -> None:
        """Encode and write one block in time order, ending a chunk every FLUSH_EVERY_S."""
        payloads = {}
        if len(rows):
            columns = self.signals.columns(rows)
            for topic, layout in self.layouts.items():
                fields = columns[topic]
                payloads[topic] = layout.encode(np.column_stack([fields[name] for name in layout.fields]))
        events = [(t, 0, i) for i, t in enumerate(rows[:, 0].tolist())]
        events += [(snap[0], 1, snap) for snap in snaps]
        events.sort(key=lambda e: (e[0], e[1]))
        for t, kind, item in events:
            if t >= self.next_flush - 1e-9:  # end the chunk: bounds what a killed run loses
                self.writer.flush()
                self.next_flush = (math.floor((t + 1e-9) / FLUSH_EVERY_S) + 1) * FLUSH_EVERY_S
            t_ns = sim_ns(t)
            if kind == 0:
                stamp = timestamp_field(t_ns)
                for topic, channel in self.channels.items():
                    channel.log(stamp + payloads[topic][item].tobytes(), log_time=t_ns)
            else:
                self.tf.log(self.tree.message(item, t_ns), log_time=t_ns)

    def close(self, summary: dict[str, str] | None) -> None:
        if summary:
            self.writer.write_metadata(METADATA_SUMMARY, summary)
        self.writer.close()
        if self.server is not None:
            self.server.stop()


def _die_with_parent() -> None:
    """On Linux, have the kernel kill this process when its parent dies (as a thread would die)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # elsewhere the parent's death ends the pipe, and the loop below ends with it


def _writer_main(conn, setup: dict[str, Any]) -> None:
    """The writer process: Ctrl-C and SIGTERM are the run's to handle; it closes on the run's word."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _die_with_parent()
    try:
        writer = _Writer(setup)
    except BaseException as exc:  # noqa: BLE001 - reported to the run, which raises it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None))
    while True:
        try:
            kind, payload = conn.recv()
        except EOFError:  # the run died without closing: leave the file as a crash would
            os._exit(1)
        try:
            if kind == "block":
                writer.write_block(*payload)
            elif kind == "close":
                writer.close(payload)
                conn.send(("closed", None))
                return
        except BaseException as exc:  # noqa: BLE001
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
            return


class McapLog:
    """An observer of the run loop that streams the run into an MCAP file (and, with live, to Foxglove).

    The run loop only copies each control period's raw values (Signals.gather, TransformTree.snapshot);
    a writer process, which owns the file, encodes and writes them in blocks of BLOCK_ROWS samples while
    MuJoCo steps. A process rather than a thread: a writer thread's Python work competes with the
    controller's for the GIL (measured: +17 % on the stabilised run against +3 % for the copying alone).
    The pipe between them holds about one block, so the log lags the run by ~0.1 s.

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
        self.signals = Signals(scene)
        self.tree = TransformTree(scene)
        self.rows = np.empty((BLOCK_ROWS, self.signals.width))
        self.filled = 0
        self.tf_snaps: list = []
        self.count = 0
        self.closed = False
        setup = {
            "model": scene.model,
            "scenario": scene.scenario,
            "path": str(self.writing),
            "signal_every": self.signal_every,
            "tf_every": self.tf_every,
            "live": live,
            "live_port": live_port,
            "metadata": self._metadata(),
            "attachments": self._attachments(scenario_source),
        }
        context = multiprocessing.get_context("spawn")
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_writer_main, args=(child, setup), name="gyromj-mcap-writer")
        self.process.start()
        child.close()
        self._expect("ready")

    def _expect(self, word: str) -> None:
        try:
            kind, detail = self.conn.recv()
        except EOFError:
            kind, detail = "error", f"the writer process ended (exit code {self.process.exitcode})"
        if kind != word:
            self.closed = True
            raise RuntimeError(f"MCAP writer for {self.path}: {detail}")

    def _metadata(self) -> dict[str, dict[str, str]]:
        s = self.scene.scenario
        run = {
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
        }
        return {METADATA_RUN: run, METADATA_PARAMETERS: {k: json.dumps(v) for k, v in s.flat().items()}}

    def _attachments(self, scenario_source: str) -> list[tuple[str, str, bytes]]:
        with quiet_empty_prefix():
            scene_xml = self.scene.spec.to_xml()
        return [
            (ATTACHMENT_SCENARIO, "application/toml", scenario_source.encode()),
            (ATTACHMENT_SCENE, "application/xml", scene_xml.encode()),
        ]

    def __call__(self, scene: Scene, d: mujoco.MjData) -> None:
        """Observer: copy this control period's raw values; the writer process encodes and writes them."""
        if self.count % self.signal_every == 0:
            self.signals.gather(d, self.rows[self.filled])
            self.filled += 1
        if self.count % self.tf_every == 0:
            self.tf_snaps.append(self.tree.snapshot(d))
        self.count += 1
        if self.filled == len(self.rows) or len(self.tf_snaps) >= BLOCK_TF:
            self._hand_over()

    def _hand_over(self) -> None:
        if self.conn.poll():  # between ready and closed the writer speaks only to report a failure
            self._expect("nothing")
        self.conn.send(("block", (self.rows[: self.filled].copy(), self.tf_snaps)))  # waits if it lags
        self.filled = 0
        self.tf_snaps = []

    def close(self, summary: dict[str, Any] | None = None) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            if self.filled or self.tf_snaps:
                self.conn.send(("block", (self.rows[: self.filled].copy(), self.tf_snaps)))
            record = {k: json.dumps(v) for k, v in summary.items()} if summary is not None else None
            self.conn.send(("close", record))
            self._expect("closed")
        finally:
            self.process.join(timeout=60)
            self.conn.close()
        if self.writing != self.path:
            os.replace(self.writing, self.path)


__all__ = ["McapLog", "LogPathError", "default_log_path", "check_output_path", "EPOCH_NS", "sim_ns"]
