"""`FlightLog`: one MCAP file per flight, written as it flies.

The file must stay readable when the flight is cut short by a crash or a kill, so the
writer runs unchunked (each record goes straight to the file, not into a chunk that is
written only when full) and flushes the file after every message: a SIGKILL loses at
most the record being written. Such a file lacks MCAP's summary and footer;
`sketchpilot.log.reader.read_flight_log` reads it anyway, and `repair_flight_log`
rewrites it as a complete file for other MCAP tools. A flight closed normally gets the
summary (schemas, channels, statistics) and footer, and any MCAP reader reads it.

Log times are the flight clock's seconds (`Clock.now_s`, simulated or monotonic) in
nanoseconds, as MCAP wants; the wall-clock start of the flight is in the metadata.
"""

from __future__ import annotations

import base64
import json
import logging
import math
import re
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np
from mcap.writer import CompressionType, Writer

from sketchpilot import __version__
from sketchpilot.command import Command
from sketchpilot.dataset.codec import command_to_json, telemetry_to_json, truth_to_json
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.dataset.store import encode_jpeg
from sketchpilot.drone.api import Frame, Telemetry
from sketchpilot.errors import FlightLogError
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.vision.tracker import TrackResult

from .messages import (
    SCHEMAS,
    TOPIC_COMMAND,
    TOPIC_EVENTS,
    TOPIC_SAMPLES,
    TOPIC_TARGETS,
    TOPIC_TELEMETRY,
    TOPIC_THUMBNAIL,
    TOPIC_TRACK,
    TOPIC_TRUTH,
    CommandSource,
    FlightEvent,
    LoggedTrack,
    TargetMark,
    event_to_json,
    track_to_json,
)

log = logging.getLogger(__name__)

PROFILE = ""  # MCAP's profile names ROS-style message definitions; ours are JSON Schemas.
METADATA_NAME = "sketchpilot.flight"


LOGS_DIR = "logs"
_LOG_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,59}")


def flight_log_path(data_dir: Path, started: datetime, name: str = "flight") -> Path:
    """A new log path: ``data_dir/logs/<UTC start>-<name>.mcap``, made unique with -2, -3...

    started: the flight's wall-clock start (time is an input: pass it in).

    Raises:
        ValueError: started has no time zone, or name is not a safe file name part.
    """
    if started.tzinfo is None:
        raise ValueError("the flight's start time must carry its time zone")
    if not _LOG_NAME.fullmatch(name):
        raise ValueError(f"log name {name!r} must be 1-60 letters, digits, '.', '_' or '-'")
    stamp = started.astimezone(UTC).strftime("%Y-%m-%dT%H-%M-%SZ")
    folder = Path(data_dir) / LOGS_DIR
    candidate = folder / f"{stamp}-{name}.mcap"
    n = 1
    while candidate.exists():
        n += 1
        candidate = folder / f"{stamp}-{name}-{n}.mcap"
    return candidate


def time_ns(now_s: float) -> int:
    """Flight-clock seconds as MCAP nanoseconds.

    Raises:
        ValueError: now_s is negative or not finite.
    """
    if not math.isfinite(now_s) or now_s < 0:
        raise ValueError(f"log time must be a finite number of seconds >= 0, got {now_s}")
    return round(now_s * 1e9)


class FlightLog:
    """Writes one flight's MCAP file. Every `log_*` method takes the flight clock's now_s.

    thumbnail_hz: thumbnails kept per second (about 2). thumbnail_width_px: their width.
    metadata: free-form strings stored once (drone, pilot, study, wall-clock start...).

    Raises:
        FlightLogError: the file exists already or cannot be created.
        ValueError: bad thumbnail settings.
    """

    def __init__(
        self,
        path: Path,
        *,
        metadata: dict[str, str] | None = None,
        thumbnail_hz: float = 2.0,
        thumbnail_width_px: int = 320,
    ) -> None:
        if not (math.isfinite(thumbnail_hz) and 0 < thumbnail_hz <= 30):
            raise ValueError(f"thumbnail rate must be in (0, 30] Hz, got {thumbnail_hz}")
        if not 16 <= thumbnail_width_px <= 1920:
            raise ValueError(f"thumbnail width must be 16-1920 px, got {thumbnail_width_px}")
        self.path = Path(path)
        self._thumb_period_s = 1.0 / thumbnail_hz
        self._thumb_width_px = thumbnail_width_px
        self._next_thumb_s: float | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._failure: str | None = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[bytes] = open(self.path, "xb")  # noqa: SIM115 (closed in close())
        except FileExistsError:
            raise FlightLogError(
                f"{self.path} exists already: a flight log is never overwritten"
            ) from None
        except OSError as exc:
            raise FlightLogError(f"cannot create flight log {self.path}: {exc}") from None
        self._writer = Writer(self._file, use_chunking=False, compression=CompressionType.NONE)
        self._writer.start(profile=PROFILE, library=f"sketchpilot {__version__}")
        self._channels: dict[str, int] = {}
        for topic, (name, schema) in SCHEMAS.items():
            schema_id = self._writer.register_schema(
                name=name, encoding="jsonschema", data=json.dumps(schema).encode()
            )
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=schema_id
            )
        self._writer.add_metadata(METADATA_NAME, {"sketchpilot": __version__, **(metadata or {})})
        self._file.flush()

    def _write(self, topic: str, now_s: float, payload: dict[str, Any]) -> None:
        stamp = time_ns(now_s)
        data = json.dumps(payload, separators=(",", ":"), allow_nan=False).encode()
        with self._lock:
            if self._closed:
                raise FlightLogError(f"flight log {self.path} is closed")
            if self._failure is not None:
                raise FlightLogError(self._failure)
            try:
                self._writer.add_message(
                    self._channels[topic], log_time=stamp, data=data, publish_time=stamp
                )
                self._file.flush()
            except OSError as exc:
                # The file may now end in a torn record: write nothing after it, so that
                # everything before stays readable (as after a kill).
                self._failure = f"flight log {self.path} stopped: {exc.strerror or exc}"
                raise FlightLogError(self._failure) from None

    def log_command(self, now_s: float, command: Command, source: CommandSource) -> None:
        self._write(TOPIC_COMMAND, now_s, {"source": source.value, **command_to_json(command)})

    def log_telemetry(self, now_s: float, telemetry: Telemetry) -> None:
        self._write(TOPIC_TELEMETRY, now_s, telemetry_to_json(telemetry))

    def log_track(self, now_s: float, frame_id: int, result: TrackResult) -> None:
        self._write(TOPIC_TRACK, now_s, track_to_json(LoggedTrack(frame_id, result)))

    def log_event(self, now_s: float, event: FlightEvent) -> None:
        self._write(TOPIC_EVENTS, now_s, event_to_json(event))

    def log_sample(self, now_s: float, sample: DatasetSample) -> None:
        self._write(TOPIC_SAMPLES, now_s, sample.to_json())

    def log_truth(self, now_s: float, truth: GroundTruth) -> None:
        self._write(TOPIC_TRUTH, now_s, truth_to_json(truth))

    def log_target(self, now_s: float, target: TargetMark) -> None:
        payload = {"name": target.name, "x_m": target.x_m, "y_m": target.y_m, "z_m": target.z_m}
        self._write(TOPIC_TARGETS, now_s, payload)

    def log_thumbnail(self, now_s: float, frame: Frame) -> bool:
        """Log a small JPEG of the frame if one is due (about thumbnail_hz); True if so."""
        if self._next_thumb_s is not None and now_s < self._next_thumb_s - 5e-4:
            return False
        if self._next_thumb_s is None or now_s - self._next_thumb_s >= self._thumb_period_s:
            self._next_thumb_s = now_s + self._thumb_period_s
        else:
            self._next_thumb_s += self._thumb_period_s
        scale = self._thumb_width_px / frame.width_px
        size = (self._thumb_width_px, max(1, round(frame.height_px * scale)))
        small = np.asarray(
            cv2.resize(frame.image, size, interpolation=cv2.INTER_AREA), dtype=np.uint8
        )
        stamp = time_ns(frame.time_s) if frame.time_s >= 0 else time_ns(now_s)
        payload = {
            "timestamp": {"sec": stamp // 10**9, "nsec": stamp % 10**9},
            "frame_id": "camera",
            "data": base64.b64encode(encode_jpeg(small, 70)).decode("ascii"),
            "format": "jpeg",
            "camera_frame_id": frame.frame_id,  # not a Foxglove field; Foxglove ignores it
        }
        self._write(TOPIC_THUMBNAIL, now_s, payload)
        return True

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def failure(self) -> str | None:
        """Why the log stopped writing (a full disk), or None."""
        return self._failure

    def close(self) -> None:
        """Write the summary and footer and close the file (safe to call twice)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                if self._failure is None:
                    self._writer.finish()  # type: ignore[no-untyped-call]
                    self._file.flush()
            except OSError as exc:
                raise FlightLogError(f"cannot finish flight log {self.path}: {exc}") from None
            finally:
                try:
                    self._file.close()
                except OSError as exc:  # unflushed bytes of a failed write
                    log.warning("closing %s: %s", self.path, exc)

    def __enter__(self) -> FlightLog:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
