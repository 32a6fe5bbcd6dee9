"""MCAP logs of a run that open well in Foxglove: 3D view of the mechanism, typed signal channels.

Written with foxglove-sdk (zstd chunks, full index and statistics), streamed as the run goes by a
writer process, the chunk ended every half simulated second so that a killed process loses less than
one second. One clock: every
``log_time``, ``publish_time`` and message ``timestamp`` is ``EPOCH_NS`` plus the simulated time.

Topics:

* ``/tf`` (``foxglove.FrameTransforms``): the whole body tree, world -> vehicle -> pedestal -> gimbal
  frames -> platform -> gyro gimbals -> rotors, pedestal -> turret -> turret platform -> rails ->
  missiles, plus ``road`` (the road sliding under the vehicle) and one ``gyroN_rotor_indicator`` per rotor;
  the mount elements (``pedestal_mount_N``, ``turret_mount_N``) and the magnified twin (``magnified_*``);
* ``/scene`` (``foxglove.SceneUpdate``): the visible geometry, frame-locked, sent once;
  ``/scene/magnified``: the twin's geometry (gyromj.foxscene), sent once;
* ``/platform/state`` (inertial attitude and rate, with ``error``, ``reference`` and ``gimbal``
  sub-messages), ``/gyros/state``, ``/motors/torque``, ``/launcher/state``: protobuf messages
  ``gyromj.PlatformState`` ... of doubles (field trees in :mod:`gyromj.signals`, encoded a block at a
  time by :mod:`gyromj.protolayout`).

The scene's geometry and transforms are :mod:`gyromj.foxscene`'s; where the files go and their
provenance, :mod:`gyromj.outputs`'.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import platform as host
from dataclasses import dataclass
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.mcap import MCAPWriteOptions

import foxglove
from gyromj.controllers.record import ControlRecord
from gyromj.errors import ConfigError, PhysicsError
from gyromj.foxscene import DEFAULT_MAGNIFICATION, TransformTree, magnified_scene_update, scene_update
from gyromj.model import Scene, quiet_empty_prefix
from gyromj.outputs import (
    Claim,
    LogPathError,
    OutputWriteError,
    check_output_path,
    git_commit,
    landing,
    partial_path,
    publish,
)
from gyromj.protolayout import MessageLayout, file_descriptor_set, timestamp_field
from gyromj.scenario import Scenario
from gyromj.signals import TOPICS, Signals
from gyromj.summary import LogRecord, RunSummary
from gyromj.supervise import die_with_parent, ignore_interrupts, interruptible, interrupts_held

EPOCH_NS = 1_262_304_000 * 10**9  # 2010-01-01T00:00:00Z (the paper's year): log time = EPOCH_NS + sim time
# The default rates of the signal topics and of /tf: the viewers warn of topics above 60 Hz, and their
# plots preload every message of a topic. A 60 s default log, measured in Lichtblick (headless, 2 cores:
# scripts/viewer.py; docs/design.md): at the control rate (1 kHz) 48 MB, 683 MB of JavaScript heap and
# 231 s until every plot is drawn; at 50 Hz 6.3 MB, 422 MB and 106 s. The full rate stays one option away
# (--signal-rate 1000).
DEFAULT_SIGNAL_RATE_HZ = 50.0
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


def sim_ns(t: float) -> int:
    return EPOCH_NS + int(round(t * 1e9))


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
        self.tree = TransformTree(scene, setup["magnification"])
        self.tf = FrameTransformsChannel("/tf", context=self.context)
        scene_channel = SceneUpdateChannel("/scene", context=self.context)
        magnified_channel = SceneUpdateChannel("/scene/magnified", context=self.context)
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
        magnified_channel.log(magnified_scene_update(scene, t0, setup["magnification"]), log_time=t0)

    def write_block(self, rows: np.ndarray, tf_rows: np.ndarray) -> None:
        """Encode and write one block (the signals' rows, the transforms' rows) in time order, ending a chunk
        every FLUSH_EVERY_S."""
        snaps = [self.tree.unpack(row) for row in tf_rows]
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


def _writer_main(conn, setup: dict[str, Any]) -> None:
    """The writer process: Ctrl-C and SIGTERM are the run's to handle; it closes on the run's word, and
    dies with the run (gyromj.supervise)."""
    ignore_interrupts()
    die_with_parent(setup["parent"])
    # The SDK logs each failed write on stderr (hundreds of lines on a full disk); the failure is
    # reported once, to the run, by the flush or close that raises.
    foxglove.set_log_level("CRITICAL")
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


@dataclass(frozen=True)
class LogOptions:
    """What a run's log is to be. path: the MCAP file; scenario_source: the scenario's TOML text (kept
    in the log); signal_every / tf_every: log the signals / transforms every that many control periods
    (None: DEFAULT_SIGNAL_RATE_HZ / DEFAULT_TF_RATE_HZ, or the control rate where it is lower);
    force: replace an existing file (once the new one is complete);
    live / live_port: also serve the channels to Foxglove on ws://127.0.0.1:live_port; magnification: of
    the deviations in the magnified twin (gyromj.foxscene); companions: also log each companion run
    beside this log (their figures reach the summary without: a log is for a person to look at)."""

    path: Path
    scenario_source: str = ""
    signal_every: int | None = None
    tf_every: int | None = None
    force: bool = False
    live: bool = False
    live_port: int = 8765
    magnification: float = DEFAULT_MAGNIFICATION
    companions: bool = False

    def __post_init__(self) -> None:  # the Python API's LogOptions, checked as the command line's options are
        from gyromj import arguments
        from gyromj.errors import ArgumentTypeError, ConfigError

        object.__setattr__(self, "path", arguments.path("path", self.path))  # (frozen: a str made a Path)
        if self.path is None or self.path.suffix != ".mcap":
            raise ConfigError(f"path must be a .mcap file, got {self.path!r}")
        if not isinstance(self.scenario_source, str):
            raise ArgumentTypeError(
                f"scenario_source must be the scenario's TOML text, got {type(self.scenario_source).__name__}"
            )
        for name in ("signal_every", "tf_every"):
            every = getattr(self, name)
            if every is not None and (isinstance(every, bool) or not isinstance(every, int) or every < 1):
                raise ConfigError(f"{name} must be a whole number of control periods >= 1 (or None), got {every!r}")
        arguments.flag("force", self.force)
        arguments.flag("live", self.live)
        arguments.flag("companions", self.companions)
        if (
            isinstance(self.live_port, bool)
            or not isinstance(self.live_port, int)
            or not 1024 <= self.live_port <= 65535
        ):
            raise ConfigError(f"live_port must be an unprivileged port, 1024 to 65535, got {self.live_port!r}")
        arguments.positive("magnification", self.magnification, allow_none=False)


def run_metadata(s: Scenario, extra: dict[str, str] | None = None) -> dict[str, dict[str, str]]:
    """The metadata every gyromj log carries (``gyromj info`` reads it): the run's provenance (scenario, seed,
    versions, commit, clock and steps) under METADATA_RUN, with ``extra`` entries, and the scenario's
    parameters under METADATA_PARAMETERS, each as JSON text."""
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
        **(extra or {}),
    }
    return {METADATA_RUN: run, METADATA_PARAMETERS: {k: json.dumps(v) for k, v in s.flat().items()}}


class McapLog:
    """A run component that streams the run into an MCAP file (and, with live, to Foxglove).

    Its lifecycle is a context (``with McapLog(scene, options) as log:``): the log is opened as
    ``FILE.partial`` (claimed, gyromj.outputs.Claim) when it is made; :meth:`finish` in the block closes
    it with the run's summary and publishes it as FILE (gyromj.outputs.publish: an existing FILE only
    with force, and only by a complete run). Leaving the block closes whatever ``finish`` did not: a
    clean exit as complete (without a summary); a PhysicsError as diverged; any other exception, after a
    simulated step, as failed (with the summary :meth:`ended` was given, if any), before one by removing
    the file (nothing of the run was written). A log that did not complete replaces no existing FILE: it
    stays ``FILE.partial``, closed, beside it (:meth:`destination`).

    The run loop only copies each control period's raw values (Signals.gather, TransformTree.snapshot);
    a writer process, which owns the file, encodes and writes them in blocks of BLOCK_ROWS samples while
    MuJoCo steps. A process rather than a thread: a writer thread's Python work competes with the
    controller's for the GIL (measured: +17 % on the stabilised run against +3 % for the copying alone).
    The pipe between them holds about one block, so the log lags the run by ~0.1 s.
    """

    def __init__(self, scene: Scene, options: LogOptions):
        path = Path(options.path)
        check_output_path(path, options.force)
        self.scene = scene
        self.path = path
        self.force = options.force
        self.state: str | None = None  # set on close: complete, interrupted, diverged (gyromj.summary)
        # The log is written as FILE.partial, held by this run, and renamed to FILE once closed: never a
        # half-written file under the final name, nor over an existing log.
        self.writing = partial_path(path)
        self.claim = Claim(self.writing)
        ctrl_hz = 1.0 / scene.scenario.sim.ctrl_dt

        def every(given: int | None, default_hz: float) -> int:
            return given if given is not None else max(1, round(ctrl_hz / default_hz))

        self.signal_every = every(options.signal_every, DEFAULT_SIGNAL_RATE_HZ)
        self.magnification = options.magnification
        self.tf_every = every(options.tf_every, DEFAULT_TF_RATE_HZ)
        self.signals = Signals(scene)
        self.tree = TransformTree(scene)
        self.rows = np.empty((BLOCK_ROWS, self.signals.width))
        self.filled = 0
        self.tf_rows = np.empty((BLOCK_TF, self.tree.width))
        self.tf_filled = 0
        self.count = 0
        self.next_due = 0  # the next period that logs signals or transforms
        self.closed = False
        self.ended_with: dict[str, Any] | None = None  # the summary a failure after the loop closes with
        setup = {
            "model": scene.model,
            "scenario": scene.scenario,
            "path": str(self.writing),
            "signal_every": self.signal_every,
            "tf_every": self.tf_every,
            "live": options.live,
            "live_port": options.live_port,
            "magnification": options.magnification,
            "metadata": self._metadata(),
            "attachments": self._attachments(options.scenario_source),
            "parent": os.getpid(),
        }
        context = multiprocessing.get_context("spawn")
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_writer_main, args=(child, setup), name="gyromj-mcap-writer")
        try:
            with interrupts_held():
                self.process.start()
            child.close()
            with interruptible():  # waiting for the writer to start: a stop ends it here (aborted below)
                self._expect("ready")
        except BaseException:  # Ctrl-C or a failure while the writer starts: leave no process, no file
            self.abort()
            raise

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if self.closed:  # finished (or aborted) in the block
            return False
        if exc is None:
            self.close()
        elif isinstance(exc, PhysicsError):
            self.close_diverged(exc)
        elif self.count:
            self.close(self.ended_with, state="failed")
        else:
            self.abort()  # nothing simulated yet: leave no file
        return False

    def read_control(self, record: ControlRecord) -> None:
        """The controller's record, logged each sampled period (signals and the reference's frame)."""
        self.signals.read_control(record)
        self.tree.read_control(record)

    def ended(self, summary: RunSummary) -> None:
        """The run's loop returned ``summary``: a failure after it (gathering companions, saving other
        outputs) closes the log, as failed, with it."""
        self.ended_with = summary.to_dict()

    def abort(self) -> None:
        """End the writer at once and remove the file it began (nothing of a run was written yet)."""
        self.closed = True
        if self.process.is_alive():
            self.process.kill()
        if self.process.pid is not None:  # (a writer that never started has nothing to join)
            self.process.join(timeout=5)
        self.conn.close()
        self.writing.unlink(missing_ok=True)
        self.claim.release()

    def _expect(self, word: str) -> None:
        try:
            kind, detail = self.conn.recv()
        except EOFError:
            kind, detail = "error", f"the writer process ended (exit code {self.process.exitcode})"
        if kind != word:
            self.closed = True
            self.claim.release()
            raise OutputWriteError(
                f"the log could not be written ({detail}); what was written before is kept in {self.writing}"
            )

    def _metadata(self) -> dict[str, dict[str, str]]:
        s = self.scene.scenario
        rates = {
            "signal_rate_hz": repr(1.0 / (s.sim.ctrl_dt * self.signal_every)),
            "tf_rate_hz": repr(1.0 / (s.sim.ctrl_dt * self.tf_every)),
            "magnification": repr(self.magnification),
        }
        return run_metadata(s, rates)

    def _attachments(self, scenario_source: str) -> list[tuple[str, str, bytes]]:
        with quiet_empty_prefix():
            scene_xml = self.scene.spec.to_xml()
        return [
            (ATTACHMENT_SCENARIO, "application/toml", scenario_source.encode()),
            (ATTACHMENT_SCENE, "application/xml", scene_xml.encode()),
        ]

    def before_step(self, d: mujoco.MjData) -> None:
        """Copy this control period's raw values; the writer process encodes and writes them."""
        count = self.count
        self.count = count + 1
        if count < self.next_due:  # (most periods: nothing is due)
            return
        if count % self.signal_every == 0:
            self.signals.gather(d, self.rows[self.filled])
            self.filled += 1
        if count % self.tf_every == 0:
            self.tree.record(d, self.tf_rows, self.tf_filled)
            self.tf_filled += 1
        self.next_due = min(-(-self.count // every) * every for every in (self.signal_every, self.tf_every))
        if self.filled == len(self.rows) or self.tf_filled == BLOCK_TF:
            self._hand_over()

    def __call__(self, scene: Scene, d: mujoco.MjData) -> None:
        self.before_step(d)

    def _hand_over(self) -> None:
        if self.conn.poll():  # between ready and closed the writer speaks only to report a failure
            self._expect("nothing")
        try:
            self.conn.send(("block", self._block()))  # waits if it lags
        except (BrokenPipeError, ConnectionError):
            self.closed = True
            self.claim.release()
            raise OutputWriteError(f"the log {self.writing} could not be written: the writer process ended") from None
        self.filled = self.tf_filled = 0

    def _block(self) -> tuple[np.ndarray, np.ndarray]:
        """The signals' and the transforms' rows gathered since the last hand-over (copies)."""
        return self.rows[: self.filled].copy(), self.tf_rows[: self.tf_filled].copy()

    def close(self, summary: dict[str, Any] | None = None, state: str = "complete") -> None:
        """Write what is left and the summary (as metadata ``gyromj.summary``), then close the file;
        state: what the summary says of the run (complete, interrupted, diverged)."""
        if self.closed:
            return
        self.closed = True
        try:
            if self.filled or self.tf_filled:
                self.conn.send(("block", self._block()))
            record = {k: json.dumps(v) for k, v in summary.items()} if summary is not None else None
            self.conn.send(("close", record))
            self._expect("closed")
        except (BrokenPipeError, EOFError, ConnectionError) as exc:
            raise OutputWriteError(
                f"the log {self.writing} could not be closed: the writer process ended ({exc})"
            ) from None
        finally:
            self.process.join(timeout=60)
            self.conn.close()
            self.claim.release()
        if self.destination(state) == self.path:
            try:
                publish(self.writing, self.path, self.force)
            except OSError as exc:
                if isinstance(exc, OutputWriteError | ConfigError):  # (Appeared says where the log is kept)
                    raise
                raise OutputWriteError(
                    f"{self.path}: could not be written ({exc.strerror or exc}); the closed log is kept as "
                    f"{self.writing}"
                ) from None
        self.state = state

    def finish(self, summary: RunSummary) -> RunSummary:
        """Close the log at the end of its run with the run's summary, which it returns naming the log
        and its state (complete, or interrupted when the run was stopped early)."""
        state = "interrupted" if summary.interrupted else "complete"
        summary = summary.with_log(LogRecord(str(self.destination(state)), state))
        self.close(summary.to_dict(), state=state)
        return summary

    def close_diverged(self, exc: PhysicsError) -> None:
        """Close the log at a divergence: what was simulated up to it, and why it ended."""
        self.close({"diverged": str(exc), "sim_time_s": exc.sim_time}, state="diverged")

    def destination(self, state: str) -> Path:
        """Where the closed log will be: FILE, unless the run did not complete and FILE holds an older
        log, which only a complete run replaces (the closed new one then stays FILE.partial)."""
        return landing(self.path, complete=state == "complete")  # (FILE.partial is self.writing)


__all__ = ["McapLog", "LogOptions", "LogPathError", "EPOCH_NS", "sim_ns"]
