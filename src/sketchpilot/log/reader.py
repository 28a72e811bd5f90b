"""Reading a flight log back, whole or cut short.

`read_flight_log` walks the file record by record with the `mcap` package's stream
reader, which needs neither the summary nor the footer, and stops quietly at a record
cut off by a crash or a kill (`FlightRecord.complete` then says so). MCAP's indexed
reader cannot open such a file; `repair_flight_log` rewrites one as a complete MCAP
file that every tool reads.
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, TypeVar

from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from sketchpilot.command import Command
from sketchpilot.dataset.codec import (
    box_from_json,
    command_from_json,
    get_bool,
    get_float,
    get_int,
    get_str,
    require_mapping,
    telemetry_from_json,
    truth_from_json,
)
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import Telemetry
from sketchpilot.errors import FlightLogError
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.vision.tracker import TrackResult

from .messages import (
    TOPIC_COMMAND,
    TOPIC_EVENTS,
    TOPIC_SAMPLES,
    TOPIC_TARGETS,
    TOPIC_TELEMETRY,
    TOPIC_THUMBNAIL,
    TOPIC_TRACK,
    TOPIC_TRUTH,
    CommandSource,
    EventKind,
    FlightEvent,
    LoggedTrack,
    TargetMark,
    Thumbnail,
)

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class Stamped(Generic[T]):
    """A logged value and its log time (flight clock, seconds)."""

    time_s: float
    value: T


@dataclass(frozen=True, slots=True)
class LoggedCommand:
    command: Command
    source: CommandSource


@dataclass(frozen=True, slots=True)
class FlightRecord:
    """Everything a flight log holds, channel by channel, in log order.

    complete: the file ends with MCAP's footer (False for a flight cut short).
    """

    path: Path
    complete: bool
    metadata: dict[str, str] = field(default_factory=dict)
    commands: tuple[Stamped[LoggedCommand], ...] = ()
    telemetry: tuple[Stamped[Telemetry], ...] = ()
    tracks: tuple[Stamped[LoggedTrack], ...] = ()
    events: tuple[Stamped[FlightEvent], ...] = ()
    samples: tuple[Stamped[DatasetSample], ...] = ()
    truths: tuple[Stamped[GroundTruth], ...] = ()
    targets: tuple[Stamped[TargetMark], ...] = ()
    thumbnails: tuple[Stamped[Thumbnail], ...] = ()

    @property
    def start_s(self) -> float | None:
        times = [c[0].time_s for c in self._channels() if c]
        return min(times) if times else None

    @property
    def end_s(self) -> float | None:
        times = [c[-1].time_s for c in self._channels() if c]
        return max(times) if times else None

    def _channels(self) -> tuple[tuple[Stamped[Any], ...], ...]:
        return (
            self.commands,
            self.telemetry,
            self.tracks,
            self.events,
            self.samples,
            self.truths,
            self.targets,
            self.thumbnails,
        )


def _command(obj: dict[str, Any]) -> LoggedCommand:
    try:
        source = CommandSource(obj.get("source"))
    except ValueError:
        raise ValueError(f"unknown command source {obj.get('source')!r}") from None
    return LoggedCommand(command_from_json(obj), source)


def _track(obj: dict[str, Any]) -> LoggedTrack:
    peak = obj.get("peak_px")
    if not isinstance(peak, list) or len(peak) != 2:
        raise ValueError(f"track.peak_px must be [x, y], got {peak!r}")
    xy = {"x": peak[0], "y": peak[1]}
    result = TrackResult(
        box_px=box_from_json(obj.get("box_px")),
        psr=get_float(obj, "psr", "track"),
        ok=get_bool(obj, "ok", "track"),
        peak_px=(get_float(xy, "x", "track.peak_px"), get_float(xy, "y", "track.peak_px")),
        # (logs written before trackers could hold have no "held")
        held="held" in obj and get_bool(obj, "held", "track"),
    )
    return LoggedTrack(get_int(obj, "frame_id", "track"), result)


def _event(obj: dict[str, Any]) -> FlightEvent:
    try:
        kind = EventKind(obj.get("kind"))
    except ValueError:
        raise ValueError(f"unknown event kind {obj.get('kind')!r}") from None

    def optional(key: str) -> str | None:
        return None if obj.get(key) is None else get_str(obj, key, "event")

    return FlightEvent(
        kind=kind,
        message=get_str(obj, "message", "event"),
        mode=optional("mode"),
        pilot=optional("pilot"),
        target=optional("target"),
    )


def _target(obj: dict[str, Any]) -> TargetMark:
    return TargetMark(
        name=get_str(obj, "name", "target"),
        x_m=get_float(obj, "x_m", "target"),
        y_m=get_float(obj, "y_m", "target"),
        z_m=get_float(obj, "z_m", "target"),
    )


def _thumbnail(obj: dict[str, Any]) -> Thumbnail:
    try:
        jpeg = base64.b64decode(get_str(obj, "data", "thumbnail"), validate=True)
    except binascii.Error:
        raise ValueError("thumbnail data is not base64") from None
    frame_id = obj.get("camera_frame_id", -1)
    return Thumbnail(frame_id if isinstance(frame_id, int) else -1, jpeg)


_DECODERS: dict[str, Callable[[dict[str, Any]], Any]] = {
    TOPIC_COMMAND: _command,
    TOPIC_TELEMETRY: telemetry_from_json,
    TOPIC_TRACK: _track,
    TOPIC_EVENTS: _event,
    TOPIC_SAMPLES: DatasetSample.from_json,
    TOPIC_TRUTH: truth_from_json,
    TOPIC_TARGETS: _target,
    TOPIC_THUMBNAIL: _thumbnail,
}
_FIELDS = {
    TOPIC_COMMAND: "commands",
    TOPIC_TELEMETRY: "telemetry",
    TOPIC_TRACK: "tracks",
    TOPIC_EVENTS: "events",
    TOPIC_SAMPLES: "samples",
    TOPIC_TRUTH: "truths",
    TOPIC_TARGETS: "targets",
    TOPIC_THUMBNAIL: "thumbnails",
}
# What the stream reader raises on a record cut off at the end of the file.
_TRUNCATED = (McapError, struct.error, EOFError)


def _records(path: Path) -> tuple[list[Any], bool]:
    """The records of an MCAP file in order, and whether the file ended with a footer."""
    records: list[Any] = []
    try:
        with open(path, "rb") as f:
            reader = StreamReader(f, skip_magic=False)
            try:
                for record in reader.records:
                    records.append(record)
            except _TRUNCATED as exc:
                if not records:
                    raise FlightLogError(f"{path} is not an MCAP flight log ({exc})") from None
                return records, False
    except OSError as exc:
        raise FlightLogError(f"cannot read flight log {path}: {exc.strerror}") from None
    complete = any(isinstance(r, Footer) for r in records)
    return records, complete


def read_flight_log(path: Path) -> FlightRecord:
    """Read a flight log, complete or cut short.

    Messages on channels sketchpilot does not know are skipped.

    Raises:
        FlightLogError: not an MCAP file, or a message that does not decode.
    """
    path = Path(path)
    records, complete = _records(path)
    topics: dict[int, str] = {}
    metadata: dict[str, str] = {}
    columns: dict[str, list[Stamped[Any]]] = {name: [] for name in _FIELDS.values()}
    for record in records:
        if isinstance(record, Channel):
            topics[record.id] = record.topic
        elif isinstance(record, Metadata):
            metadata.update(record.metadata)
        elif isinstance(record, Message):
            topic = topics.get(record.channel_id)
            if topic not in _DECODERS:
                continue
            time_s = record.log_time / 1e9
            try:
                value = _DECODERS[topic](dict(require_mapping(json.loads(record.data), topic)))
            except (ValueError, UnicodeDecodeError) as exc:
                raise FlightLogError(
                    f"{path}: a {topic} message at {time_s:.3f} s does not decode: {exc}"
                ) from None
            columns[_FIELDS[topic]].append(Stamped(time_s, value))
    return FlightRecord(
        path=path,
        complete=complete,
        metadata=metadata,
        **{name: tuple(values) for name, values in columns.items()},
    )


def repair_flight_log(path: Path, out: Path) -> int:
    """Rewrite a flight log (typically one cut short) as a complete MCAP file.

    Returns the number of messages copied.

    Raises:
        FlightLogError: the log cannot be read, or out exists or cannot be written.
    """
    records, _ = _records(Path(path))
    try:
        f = open(out, "xb")  # noqa: SIM115 (closed below)
    except OSError as exc:
        raise FlightLogError(f"cannot create {out}: {exc.strerror}") from None
    count = 0
    with f:
        writer = Writer(f, compression=CompressionType.NONE)
        writer.start(profile="", library="sketchpilot repair")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for record in records:
            if isinstance(record, Schema) and record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(
                    record.name, record.encoding, record.data
                )
            elif isinstance(record, Channel) and record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic,
                    record.message_encoding,
                    schema_ids.get(record.schema_id, 0),
                    dict(record.metadata),
                )
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                writer.add_message(
                    channel_ids[record.channel_id],
                    log_time=record.log_time,
                    data=record.data,
                    publish_time=record.publish_time,
                    sequence=record.sequence,
                )
                count += 1
        writer.finish()  # type: ignore[no-untyped-call]
    return count
