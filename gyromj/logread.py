"""Reading gyromj's MCAP logs back: a summary (``gyromj info``) and time series (``gyromj plot``).

The reader streams the file linearly (the ``mcap`` package's StreamReader), so it also reads a log that
was never closed (a killed run: no summary, no index) up to its last complete chunk, and says so.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.records import Attachment, Channel, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from gyromj.arguments import not_a_file
from gyromj.errors import echo
from gyromj.mcaplog import EPOCH_NS, METADATA_PARAMETERS, METADATA_RUN, METADATA_SUMMARY

MCAP_MAGIC = b"\x89MCAP0\r\n"


class LogReadError(ValueError):
    """The file is not an MCAP file, or cannot be read at all."""


@dataclass
class LogInfo:
    path: Path
    closed: bool
    stop_reason: str  # "" when closed, else what ended the read ("truncated" ...)
    message_counts: Counter = field(default_factory=Counter)
    schemas: dict[str, str] = field(default_factory=dict)  # topic -> schema name
    first_ns: int | None = None
    last_ns: int | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) / 1e9


def _check_magic(path: Path) -> None:
    if why := not_a_file(path):
        raise LogReadError(f"{path}: {why}")
    with path.open("rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise LogReadError(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes)")


def scan(path: Path, topics: set[str] | None = None, on_message=None) -> LogInfo:
    """Read the whole file linearly; call on_message(topic, log_time_ns, data, schema) for messages on
    topics (schema: the mcap Schema record, or None)."""
    path = Path(path)
    _check_magic(path)
    info = LogInfo(path=path, closed=False, stop_reason="")
    channels: dict[int, str] = {}
    schemas: dict[int, Schema] = {}
    channel_schema: dict[int, Schema | None] = {}
    saw_footer = saw_data_end = False
    with path.open("rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record.topic
                    channel_schema[record.id] = schemas.get(record.schema_id)
                    info.schemas[record.topic] = getattr(channel_schema[record.id], "name", "")
                elif isinstance(record, Message):
                    topic = channels.get(record.channel_id, "?")
                    info.message_counts[topic] += 1
                    t = record.log_time
                    info.first_ns = t if info.first_ns is None else min(info.first_ns, t)
                    info.last_ns = t if info.last_ns is None else max(info.last_ns, t)
                    if on_message is not None and (topics is None or topic in topics):
                        on_message(topic, t, record.data, channel_schema.get(record.channel_id))
                elif isinstance(record, Metadata):
                    info.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Attachment):
                    info.attachments[record.name] = bytes(record.data)
                elif isinstance(record, DataEnd):
                    saw_data_end = True
                elif isinstance(record, Footer):
                    saw_footer = True
        except LogReadError:  # a message the caller could not decode: not a truncation
            raise
        except Exception as exc:  # noqa: BLE001 - any decoding failure ends a truncated file the same way
            info.stop_reason = f"truncated or damaged after the last complete record ({type(exc).__name__})"
    info.closed = saw_footer and saw_data_end and not info.stop_reason
    if not info.closed and not info.stop_reason:
        info.stop_reason = "the file ends without a summary: the writer did not close it"
    return info


def decoded(record: Any) -> dict[str, Any]:
    """A metadata record's values as gyromj wrote them (JSON text); a value that is not JSON stays text, and
    a record that is not a mapping (a crafted file) reads as empty."""
    if not isinstance(record, dict):
        return {}
    out: dict[str, Any] = {}
    for key, text in record.items():
        try:
            out[key] = json.loads(text)
        except (ValueError, TypeError, RecursionError):
            out[key] = text
    return out


def number(value: Any) -> float | None:
    """A finite or infinite number, or None for anything else (a crafted log's text, a list, a bool)."""
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return None


def shown(value: Any, limit: int = 240) -> str:
    """A metadata value as text, cut to a line (a crafted log's may be huge)."""
    return echo(value if isinstance(value, str) else repr(value), limit)


def describe(info: LogInfo) -> str:
    """The text of ``gyromj info``. A value the log holds in an unexpected form is shown as it is, never
    raised on: the file may come from another program."""
    run = info.metadata.get(METADATA_RUN, {})
    run = run if isinstance(run, dict) else {}
    parameters = decoded(info.metadata.get(METADATA_PARAMETERS, {}))
    summary = decoded(info.metadata.get(METADATA_SUMMARY, {}))

    def got(mapping: dict[str, Any], key: str) -> str:
        return shown(mapping[key]) if key in mapping else "?"

    lines = [f"file       {info.path}"]
    lines.append("closed     yes" if info.closed else f"closed     NO: {info.stop_reason}")
    if info.first_ns is not None:
        simulated = number(summary.get("sim_time_s"))
        simulated_text = f"; the run simulated {simulated:.3f} s" if simulated is not None else ""
        lines.append(
            f"duration   {info.duration_s:.3f} s of messages (simulated t = {(info.first_ns - EPOCH_NS) / 1e9:.3f} "
            f"to {(info.last_ns - EPOCH_NS) / 1e9:.3f} s{simulated_text})"
        )
    line = f"scenario   {got(run, 'scenario')}, seed {got(run, 'seed')}, control.mode {got(parameters, 'control.mode')}"
    if "control.state_source" in parameters:  # logs made before the realisable loop have none
        line += f", control.state_source {got(parameters, 'control.state_source')}"
    lines.append(line)
    lines.append(
        f"versions   gyromj {got(run, 'gyromj_version')}, MuJoCo {got(run, 'mujoco_version')}, "
        f"commit {got(run, 'git_commit')}"
    )
    signal_hz, tf_hz, ctrl_dt = (number(run.get(k)) for k in ("signal_rate_hz", "tf_rate_hz", "ctrl_dt_s"))
    if signal_hz is not None:
        rates = f"signals {signal_hz:g} Hz, transforms {tf_hz if tf_hz is not None else float('nan'):g} Hz"
        magnification = number(run.get("magnification"))
        if magnification is not None:
            rates += f", magnified twin x{magnification:g}"
        step_s = number(run.get("sim_timestep_s"))
        step = f", physics step {step_s * 1e3:.4g} ms" if step_s is not None else ""
        period = f"control period {ctrl_dt * 1e3:g} ms" if ctrl_dt is not None else "control period ?"
        lines.append(f"rates      {rates} ({period}{step})")
    lines.append(f"messages   {sum(info.message_counts.values())}")
    for topic in sorted(info.message_counts):
        lines.append(f"  {topic:<20} {info.message_counts[topic]:>9}  {info.schemas.get(topic, '')}")
    if info.attachments:
        lines.append("attached   " + ", ".join(sorted(info.attachments)))
    if summary:
        headline = {k: summary[k] for k in ("sim_time_s", "wall_time_s", "interrupted") if k in summary}
        lines.append(
            "summary    "
            + ", ".join(f"{k} {v:.6g}" if isinstance(v, float) else f"{k} {shown(v)}" for k, v in headline.items())
        )
        lines += _results(summary)
    return "\n".join(lines)


def _results(values: dict[str, Any]) -> list[str]:
    """The run's headline figures from the summary it was closed with (an unmeasured one with its reason;
    one in an unexpected form shown as it is)."""
    why = values.get("unmeasured")
    why = why if isinstance(why, dict) else {}

    def figure(key: str, show) -> str:
        value = values.get(key)
        if value is None:
            return f"not measured ({shown(why.get(key, 'not in this log'))})"
        if isinstance(value, bool | str):  # (True would print as 1e3 mrad)
            return f"{shown(value)} (not a figure gyromj writes)"
        try:
            return show(value)
        except (TypeError, ValueError, AttributeError):
            return f"{shown(value)} (not a figure gyromj writes)"

    out = []
    if "platform_rms_error_rad" in values:
        out.append(
            "results    platform inertial attitude error: rms "
            + figure("platform_rms_error_rad", lambda v: f"{1e3 * v:.3g} mrad")
            + ", peak " + figure("platform_peak_error_rad", lambda v: f"{1e3 * v:.3g} mrad")
            + "; settling " + figure("settling_time_s", lambda v: f"to 2 % at {v:.3f} s")
        )  # fmt: skip
    if "isolation_db" in values:
        out.append("           isolation [dB] " + figure("isolation_db", lambda v: ", ".join(
            f"{k} Hz {d:.1f}" for k, d in v.items())))  # fmt: skip
    if values.get("tracking_error_rel") is not None:
        cone = figure("tracking_error_rel", lambda v: f"{100 * v:.2f} % of the cone")
        out.append(f"           cone tracking error {cone}")
    sigmas = {k: v for k, v in values.items() if k.startswith("sigma_accel_") and not k.endswith("_spread")}
    if sigmas and all(v is not None for v in sigmas.values()):
        axis = {k: k.removeprefix("sigma_accel_").removesuffix("_rad_s2") for k in sigmas}
        named = ", ".join(figure(k, lambda v, k=k: f"{axis[k]} {v:.3g}") for k in sigmas)
        out.append("           launcher sigma of angular acceleration [rad/s^2]: " + named)
    return out


def message_class(schema: Schema):
    """The protobuf message class of a schema record (its FileDescriptorSet, dependencies first)."""
    pool = descriptor_pool.DescriptorPool()
    files = list(descriptor_pb2.FileDescriptorSet.FromString(schema.data).file)
    added: set[str] = set()
    while files:
        ready = [fd for fd in files if all(dep in added for dep in fd.dependency)]
        if not ready:
            raise LogReadError(f"schema {schema.name}: unresolved dependencies")
        for fd in ready:
            pool.Add(fd)
            added.add(fd.name)
            files.remove(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def flatten(message, prefix: str = "", out: dict[str, float] | None = None) -> dict[str, float]:
    """{dotted field: value} of a decoded protobuf message of doubles (the timestamp left out)."""
    out = {} if out is None else out
    for descriptor in message.DESCRIPTOR.fields:
        if descriptor.name == "timestamp" and not prefix:
            continue
        value = getattr(message, descriptor.name)
        if descriptor.message_type is not None:
            flatten(value, f"{prefix}{descriptor.name}.", out)
        else:
            out[prefix + descriptor.name] = value
    return out


def read_series(path: Path, topics: list[str]) -> tuple[LogInfo, dict[str, dict[str, np.ndarray]]]:
    """Time series of every numeric field: {topic: {"t": sim time [s], "field.sub": values}}."""
    rows: dict[str, list[tuple[float, dict[str, float]]]] = defaultdict(list)
    classes: dict[int, Any] = {}

    def collect(topic: str, t_ns: int, data: bytes, schema: Schema | None) -> None:
        if schema is None or schema.encoding != "protobuf":
            return
        try:
            if schema.id not in classes:
                classes[schema.id] = message_class(schema)
            message = classes[schema.id].FromString(data)
        except LogReadError:
            raise
        except Exception as exc:  # noqa: BLE001 - protobuf's decode errors have no common base
            t = (t_ns - EPOCH_NS) / 1e9
            raise LogReadError(
                f"{path}: the message on {topic} at t = {t:.4f} s cannot be decoded as {schema.name} "
                f"({type(exc).__name__}): the file is damaged"
            ) from None
        rows[topic].append(((t_ns - EPOCH_NS) / 1e9, flatten(message)))

    info = scan(path, set(topics), collect)
    series: dict[str, dict[str, np.ndarray]] = {}
    for topic, samples in rows.items():
        keys = samples[0][1].keys()
        series[topic] = {"t": np.array([t for t, _ in samples])}
        for key in keys:
            series[topic][key] = np.array([row[key] for _, row in samples])
    return info, series
