"""The WebSocket schema: every JSON message between the page and the server.

Each message is a frozen dataclass with `to_json()` (a JSON-ready dict, with its
`type`) and, from the browser, `from_json(obj)` (which validates everything and raises
`InvalidMessage`). `web/static/js/socket.js` builds and reads the same fields, units
included. This module is the schema's one entry: it names every message.

Browser to server (`client_messages.py`): `stroke`, `button`, `target`, `settings`,
`ping`, for semi-autonomous flight `orbit` and `collect`, and `stick` (continuous
sticks). Server to browser (here): `hello` (once, on connect), `state` (10 Hz and on
every change; also `/api/state`), `overlay` (per tracked frame), `event` (errors,
warnings), `pong`. What they are made of: `wire.py`.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass
from typing import ClassVar

from sketchpilot.control.loop import CollectionStatus, TrackStatus
from sketchpilot.control.orbit import OrbitStatus
from sketchpilot.geometry import BoxPx
from sketchpilot.web.client_messages import (
    Action,
    ButtonMsg,
    ClientMessage,
    CollectMsg,
    OrbitMsg,
    PingMsg,
    SettingsMsg,
    StickMsg,
    StrokeMsg,
    StrokePhase,
    TargetMsg,
    Toggle,
    parse_client_message,
)
from sketchpilot.web.wire import (
    MAX_MESSAGE_BYTES,
    MAX_NAME_CHARS,
    MAX_STROKE_POINTS,
    MAX_TARGET_POINTS,
    InvalidMessage,
    Message,
    to_plain,
)

__all__ = [
    "MAX_MESSAGE_BYTES",
    "MAX_NAME_CHARS",
    "MAX_STROKE_POINTS",
    "MAX_TARGET_POINTS",
    "Action",
    "ButtonMsg",
    "ClientInfo",
    "ClientMessage",
    "CollectMsg",
    "EventLevel",
    "EventMsg",
    "HelloMsg",
    "InvalidMessage",
    "OrbitMsg",
    "OverlayMsg",
    "PingMsg",
    "PongMsg",
    "ServerMessage",
    "SettingsMsg",
    "SimPose",
    "StateMsg",
    "StickMsg",
    "StrokeMsg",
    "StrokePhase",
    "TargetMsg",
    "Toggle",
    "encode",
    "parse_client_message",
    "to_plain",
]


class EventLevel(enum.Enum):
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


@dataclass(frozen=True, slots=True)
class ClientInfo:
    client_id: str
    name: str


@dataclass(frozen=True, slots=True)
class HelloMsg(Message):
    """Sent once on connect: who this client is, the camera, and the limits it must keep."""

    TYPE: ClassVar[str] = "hello"
    you: ClientInfo
    camera_width_px: int
    camera_height_px: int
    camera_fps: float
    dead_man_ms: float
    lease_ms: float
    max_message_bytes: int = MAX_MESSAGE_BYTES


@dataclass(frozen=True, slots=True)
class SimPose:
    """The simulator's ground-truth pose (world frame, see geometry.py)."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class StateMsg(Message):
    """The shared state every client sees (and `/api/state` returns).

    time_s: server clock. pilot: who holds the pads (None: nobody); client_count: how
    many browsers are connected (a count, so the message does not grow with them).
    yaw_rad, velocity_m_s: from the telemetry (velocity in the
    body frame, FLU: forward, left, up). telemetry_age_ms: how old the newest telemetry is (None
    before the first): the drone link's health. command: the command flown now as
    [roll, pitch, vz, yaw_rate]. video_*: the MJPEG stream (fps delivered by the drone,
    capture-to-send latency measured by the server, viewer count). loop_p99_ms: the
    control loop's p99 tick lateness. orbit: an orbit's progress (phase "framing",
    "circling" or "searching", turned_deg, angle_deg, framing_frac, radius_m,
    max_radius_m, search_left_s), None outside an orbit; collection.coverage is the view
    coverage of the photos kept so far (0-1).
    """

    TYPE: ClassVar[str] = "state"
    time_s: float
    drone_state: str
    battery_pct: float | None
    altitude_m: float | None
    yaw_rad: float | None
    velocity_m_s: tuple[float, float, float] | None
    mode: str
    pilot: ClientInfo | None
    client_count: int
    track: TrackStatus | None
    target_box_px: BoxPx | None
    stopped: bool
    speed_limit: float
    warnings: tuple[str, ...]
    collection: CollectionStatus | None
    sim_pose: SimPose | None
    telemetry_age_ms: float | None
    command: tuple[float, float, float, float]
    video_fps: float
    video_latency_ms: float | None
    video_viewers: int
    loop_p99_ms: float
    orbit: OrbitStatus | None = None


@dataclass(frozen=True, slots=True)
class OverlayMsg(Message):
    """The tracked box on one frame, for drawing over the video (held: not ok, but
    still followed, with no photo kept: `TrackResult.held`)."""

    TYPE: ClassVar[str] = "overlay"
    frame_id: int
    box_px: BoxPx
    psr: float
    ok: bool
    held: bool = False


@dataclass(frozen=True, slots=True)
class EventMsg(Message):
    """Something the user must see: code is stable for scripts, text is for people."""

    TYPE: ClassVar[str] = "event"
    level: EventLevel
    code: str
    text: str

    def __post_init__(self) -> None:
        if not self.code.replace("_", "").isalnum():
            raise ValueError(f"event code must be a word, got {self.code!r}")


@dataclass(frozen=True, slots=True)
class PongMsg(Message):
    TYPE: ClassVar[str] = "pong"
    t_ms: float


ServerMessage = HelloMsg | StateMsg | OverlayMsg | EventMsg | PongMsg


def encode(message: ServerMessage | ClientMessage) -> str:
    """The message as compact JSON text."""
    return json.dumps(message.to_json(), separators=(",", ":"), allow_nan=False)
