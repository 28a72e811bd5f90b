"""What a flight log records: its channels, their message types and JSON Schemas.

Every channel is JSON-encoded with a JSON Schema (draft 2020-12), so MCAP tools such as
Foxglove show the fields by name. Field names carry their units, as everywhere in
sketchpilot. The thumbnail channel follows Foxglove's ``foxglove.CompressedImage``
(JPEG bytes as base64 in JSON), so Foxglove shows it as video.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.tracker import TrackResult

TOPIC_COMMAND = "/command"
TOPIC_TELEMETRY = "/telemetry"
TOPIC_TRACK = "/track"
TOPIC_EVENTS = "/events"
TOPIC_SAMPLES = "/dataset/samples"
TOPIC_TRUTH = "/sim/ground_truth"
TOPIC_TARGETS = "/study/targets"
TOPIC_THUMBNAIL = "/camera/thumbnail"


class CommandSource(enum.Enum):
    """Who a command sent to the drone came from."""

    PILOT = "pilot"
    AUTOPILOT = "autopilot"
    SAFETY = "safety"  # hover on a lapsed stroke, stop, land, emergency, back-off


class EventKind(enum.Enum):
    """What happened: one kind per event of the flight."""

    MODE = "mode"  # the mode changed (mode: the new one)
    WARNING = "warning"  # shown to the pilots (too close, low battery, target lost)
    CRASH = "crash"
    PILOT = "pilot"  # who holds the sticks changed (pilot: their name, "" for nobody)
    TAKEOFF = "takeoff"
    LAND = "land"
    TARGET_SELECTED = "target_selected"  # target: its label
    TARGET_REACHED = "target_reached"  # target: a study target's name
    COLLECTION = "collection"  # collection started or stopped (message says which)
    INFO = "info"


@dataclass(frozen=True, slots=True)
class FlightEvent:
    """One event. mode, pilot and target are set for the kinds that name them.

    Raises:
        ValueError: an event of kind MODE without a mode, or TARGET_REACHED without a
            target.
    """

    kind: EventKind
    message: str = ""
    mode: str | None = None
    pilot: str | None = None
    target: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, EventKind):
            raise ValueError(f"event kind must be an EventKind, got {self.kind!r}")
        if self.kind is EventKind.MODE and not self.mode:
            raise ValueError("a mode event must name the new mode")
        if self.kind is EventKind.TARGET_REACHED and not self.target:
            raise ValueError("a target_reached event must name the target")


@dataclass(frozen=True, slots=True)
class TargetMark:
    """A place the flight should reach (a study's target), world frame, metres."""

    name: str
    x_m: float
    y_m: float
    z_m: float


@dataclass(frozen=True, slots=True)
class LoggedTrack:
    """A tracker result and the camera frame it was computed on."""

    frame_id: int
    result: TrackResult


@dataclass(frozen=True, slots=True)
class Thumbnail:
    """A small camera JPEG from the flight."""

    frame_id: int
    jpeg: bytes


def _obj(properties: dict[str, Any], required: list[str] | None = None) -> dict[str, Any]:
    return {
        "type": "object",
        "properties": properties,
        "required": list(properties) if required is None else required,
    }


_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}
_BOX = _obj({"x": _NUM, "y": _NUM, "w": _NUM, "h": _NUM})
_NULLABLE_STR = {"type": ["string", "null"]}
_POSE = _obj({k: _NUM for k in ("x_m", "y_m", "z_m", "yaw_rad", "roll_rad", "pitch_rad")})
_TELEMETRY = _obj(
    {
        "time_s": _NUM,
        "state": {"type": "string"},
        "battery_pct": _NUM,
        "altitude_m": _NUM,
        "roll_rad": _NUM,
        "pitch_rad": _NUM,
        "yaw_rad": _NUM,
        "vx_m_s": _NUM,
        "vy_m_s": _NUM,
        "vz_m_s": _NUM,
    }
)

# (schema name, JSON Schema) per topic.
SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    TOPIC_COMMAND: (
        "sketchpilot.Command",
        _obj(
            {
                "source": {"enum": [s.value for s in CommandSource]},
                "roll": _NUM,
                "pitch": _NUM,
                "vz": _NUM,
                "yaw_rate": _NUM,
            }
        ),
    ),
    TOPIC_TELEMETRY: ("sketchpilot.Telemetry", _TELEMETRY),
    TOPIC_TRACK: (
        "sketchpilot.TrackResult",
        _obj(
            {
                "frame_id": _INT,
                "box_px": _BOX,
                "psr": _NUM,
                "ok": {"type": "boolean"},
                "peak_px": {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2},
                "held": {"type": "boolean"},
            },
            # (logs written before trackers could hold have no "held")
            required=["frame_id", "box_px", "psr", "ok", "peak_px"],
        ),
    ),
    TOPIC_EVENTS: (
        "sketchpilot.FlightEvent",
        _obj(
            {
                "kind": {"enum": [k.value for k in EventKind]},
                "message": _STR,
                "mode": _NULLABLE_STR,
                "pilot": _NULLABLE_STR,
                "target": _NULLABLE_STR,
            },
            required=["kind", "message"],
        ),
    ),
    TOPIC_SAMPLES: (
        "sketchpilot.DatasetSample",
        _obj(
            {
                "index": _INT,
                "image_file": _STR,
                "width_px": _INT,
                "height_px": _INT,
                "box_px": _BOX,
                "psr": _NUM,
                "capture_time_s": _NUM,
                "frame_id": _INT,
                "label": _STR,
                "telemetry": {"anyOf": [_TELEMETRY, {"type": "null"}]},
                "truth_pose": {"anyOf": [_POSE, {"type": "null"}]},
                "target_bearing_rad": {"type": ["number", "null"]},
            },
            required=["index", "image_file", "box_px", "psr", "label"],
        ),
    ),
    TOPIC_TRUTH: (
        "sketchpilot.GroundTruth",
        _obj(
            {
                "frame_id": _INT,
                "time_s": _NUM,
                "pose": _POSE,
                "objects": {
                    "type": "array",
                    "items": _obj(
                        {
                            "name": _STR,
                            "label": _STR,
                            "box_px": {"anyOf": [_BOX, {"type": "null"}]},
                            "visible": {"type": "boolean"},
                            "position_m": {"type": "array", "items": _NUM},
                            "distance_m": _NUM,
                            "bearing_rad": _NUM,
                        }
                    ),
                },
            }
        ),
    ),
    TOPIC_TARGETS: (
        "sketchpilot.TargetMark",
        _obj({"name": _STR, "x_m": _NUM, "y_m": _NUM, "z_m": _NUM}),
    ),
    TOPIC_THUMBNAIL: (
        "foxglove.CompressedImage",
        _obj(
            {
                "timestamp": _obj({"sec": _INT, "nsec": _INT}),
                "frame_id": _STR,
                "data": {"type": "string", "contentEncoding": "base64"},
                "format": _STR,
                "camera_frame_id": _INT,
            },
            required=["timestamp", "frame_id", "data", "format"],
        ),
    ),
}


def track_to_json(track: LoggedTrack) -> dict[str, Any]:
    r = track.result
    box: BoxPx = r.box_px
    return {
        "frame_id": track.frame_id,
        "box_px": {"x": box.x, "y": box.y, "w": box.w, "h": box.h},
        "psr": r.psr,
        "ok": r.ok,
        "peak_px": [r.peak_px[0], r.peak_px[1]],
        "held": r.held,
    }


def event_to_json(event: FlightEvent) -> dict[str, Any]:
    return {
        "kind": event.kind.value,
        "message": event.message,
        "mode": event.mode,
        "pilot": event.pilot,
        "target": event.target,
    }
