"""The WebSocket schema: every JSON message between the page and the server.

Each message is a frozen dataclass with `to_json()` (a JSON-ready dict, with its
`type`) and `from_json(obj)` (which validates everything and raises `InvalidMessage`).
`web/static/js/socket.js` builds and reads the same fields, units included.

Browser to server: `stroke`, `button`, `target`, `settings`, `ping`, for
semi-autonomous flight `orbit` and `collect`, and `stick` (continuous sticks).
Server to browser: `hello` (once, on connect), `state` (10 Hz and on every change; also
`/api/state`), `overlay` (per tracked frame), `event` (errors, warnings), `pong`.
"""

from __future__ import annotations

import enum
import json
from collections.abc import Mapping
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, ClassVar

from sketchpilot.control.autopilot import DEFAULT_ORBIT_SPEED_DEG_S, OrbitDirection, OrbitPlan
from sketchpilot.control.loop import CollectionStatus, TrackStatus
from sketchpilot.control.orbit import OrbitStatus
from sketchpilot.errors import MalformedPacket
from sketchpilot.geometry import BoxPx
from sketchpilot.sketch import MAX_COORD, Pad, check_speed_limit

MAX_MESSAGE_BYTES = 64 * 1024
MAX_STROKE_POINTS = 256
MAX_TARGET_POINTS = 2048
MAX_NAME_CHARS = 32


class InvalidMessage(MalformedPacket):
    """A message from a browser that does not follow this schema."""


class StrokePhase(enum.Enum):
    START = "start"
    MOVE = "move"
    END = "end"


class Action(enum.Enum):
    """The buttons. stop, land and emergency are accepted from every client, always."""

    TAKEOFF = "takeoff"
    LAND = "land"
    STOP = "stop"
    GO = "go"
    EMERGENCY = "emergency"
    RESET = "reset"

    @property
    def safety(self) -> bool:
        return self in (Action.STOP, Action.LAND, Action.EMERGENCY)


class EventLevel(enum.Enum):
    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


def to_plain(value: Any) -> Any:
    """A dataclass tree as JSON-ready values: enums by value, boxes as [x, y, w, h]."""
    if isinstance(value, BoxPx):
        return value.as_list()
    if isinstance(value, enum.Enum):
        return value.value
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, (tuple, list)):
        return [to_plain(v) for v in value]
    return value


class _Message:
    """`to_json()` for the message dataclasses: their fields, plus `type`."""

    __slots__ = ()
    TYPE: ClassVar[str]

    def to_json(self) -> dict[str, Any]:
        plain: dict[str, Any] = to_plain(self)
        return {"type": self.TYPE, **plain}


# --- validation helpers -------------------------------------------------------------


def _fields(obj: Mapping[str, Any], kind: str, required: set[str], optional: set[str]) -> None:
    keys = set(obj) - {"type"}
    missing = required - keys
    if missing:
        raise InvalidMessage(f"{kind} message lacks {', '.join(sorted(missing))}")
    unknown = keys - required - optional
    if unknown:
        raise InvalidMessage(f"{kind} message has unknown field(s) {', '.join(sorted(unknown))}")


def _number(obj: Mapping[str, Any], key: str, lo: float, hi: float) -> float:
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidMessage(f"{key} must be a number, got {type(value).__name__}")
    # Compared as they are: a JSON integer may have hundreds of digits, past any float.
    if not (lo <= value <= hi):  # NaN compares false too
        shown = repr(value) if isinstance(value, float) or abs(value) < 1e15 else "far more"
        raise InvalidMessage(f"{key} must be between {lo:g} and {hi:g}, got {shown}")
    return float(value)


def _enum(cls: type[enum.Enum], obj: Mapping[str, Any], key: str) -> Any:
    value = obj[key]
    try:
        return cls(value)
    except ValueError:
        choices = ", ".join(str(m.value) for m in cls)
        raise InvalidMessage(f"{key} must be one of {choices}, got {value!r}") from None


def _points(value: Any, key: str, max_points: int, bound: float) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, list):
        raise InvalidMessage(f"{key} must be a list of [x, y] points")
    if len(value) > max_points:
        raise InvalidMessage(f"{key} has {len(value)} points; at most {max_points} are allowed")
    points: list[tuple[float, float]] = []
    for point in value:
        if not (isinstance(point, list) and len(point) == 2):
            raise InvalidMessage(f"each point of {key} must be [x, y], got {point!r}")
        pair = {"x": point[0], "y": point[1]}
        points.append((_number(pair, "x", -bound, bound), _number(pair, "y", -bound, bound)))
    return tuple(points)


def _box(value: Any, key: str) -> BoxPx:
    if not (isinstance(value, list) and len(value) == 4):
        raise InvalidMessage(f"{key} must be [x, y, w, h] in pixels")
    named = dict(zip(("x", "y", "w", "h"), value, strict=True))
    x, y, w, h = (_number(named, k, -1e6, 1e6) for k in ("x", "y", "w", "h"))
    if w <= 0 or h <= 0:
        raise InvalidMessage(f"{key} must have a positive width and height")
    return BoxPx(x, y, w, h)


# --- browser to server ----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class StrokeMsg(_Message):
    """A stroke on a pad: its points so far in pad-normalised coordinates (see sketch.py).

    The command follows the vector from the first point to the last; `end` means the
    finger lifted (points may then be empty). The page resends a held stroke (phase
    move) at least 10 times a second.
    """

    TYPE: ClassVar[str] = "stroke"
    pad: Pad
    phase: StrokePhase
    points: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if self.phase is not StrokePhase.END and not self.points:
            raise InvalidMessage(f"a stroke {self.phase.value} needs at least one point")
        if len(self.points) > MAX_STROKE_POINTS:
            raise InvalidMessage(f"a stroke has at most {MAX_STROKE_POINTS} points")

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> StrokeMsg:
        _fields(obj, cls.TYPE, {"pad", "phase", "points"}, set())
        return cls(
            pad=_enum(Pad, obj, "pad"),
            phase=_enum(StrokePhase, obj, "phase"),
            points=_points(obj["points"], "points", MAX_STROKE_POINTS, MAX_COORD),
        )


@dataclass(frozen=True, slots=True)
class ButtonMsg(_Message):
    TYPE: ClassVar[str] = "button"
    action: Action

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> ButtonMsg:
        _fields(obj, cls.TYPE, {"action"}, set())
        return cls(action=_enum(Action, obj, "action"))


@dataclass(frozen=True, slots=True)
class TargetMsg(_Message):
    """A target selection in camera-image pixels: a box, or the points of a circle stroke.

    Exactly one of `box_px` ([x, y, w, h]) and `points_px` ([[x, y], ...], at least 3)
    is given. `enclosing_box()` is the paper's (x_min, y_min, x_max, y_max) box.
    """

    TYPE: ClassVar[str] = "target"
    box_px: BoxPx | None = None
    points_px: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        if (self.box_px is None) == (self.points_px is None):
            raise InvalidMessage("a target needs exactly one of box_px and points_px")
        if self.points_px is not None and len(self.points_px) < 3:
            raise InvalidMessage("a circled target needs at least 3 points")

    def enclosing_box(self) -> BoxPx:
        if self.box_px is not None:
            return self.box_px
        assert self.points_px is not None
        xs = [p[0] for p in self.points_px]
        ys = [p[1] for p in self.points_px]
        if max(xs) <= min(xs) or max(ys) <= min(ys):
            raise InvalidMessage("the circled area has no width or no height")
        return BoxPx.from_corners(min(xs), min(ys), max(xs), max(ys))

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> TargetMsg:
        _fields(obj, cls.TYPE, set(), {"box_px", "points_px"})
        box = _box(obj["box_px"], "box_px") if obj.get("box_px") is not None else None
        points = None
        if obj.get("points_px") is not None:
            points = _points(obj["points_px"], "points_px", MAX_TARGET_POINTS, 1e6)
        return cls(box_px=box, points_px=points)


@dataclass(frozen=True, slots=True)
class SettingsMsg(_Message):
    """Settings: speed_limit (fraction in [0, 1], for every pilot), this client's name."""

    TYPE: ClassVar[str] = "settings"
    speed_limit: float | None = None
    name: str | None = None

    def __post_init__(self) -> None:
        if self.speed_limit is not None:
            try:
                check_speed_limit(self.speed_limit)
            except ValueError as exc:
                raise InvalidMessage(str(exc)) from None
        if self.name is not None:
            name = self.name.strip()
            if not 1 <= len(name) <= MAX_NAME_CHARS or not name.isprintable():
                raise InvalidMessage(f"a name is 1-{MAX_NAME_CHARS} printable characters")
            object.__setattr__(self, "name", name)
        if self.speed_limit is None and self.name is None:
            raise InvalidMessage("settings message changes nothing")

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> SettingsMsg:
        _fields(obj, cls.TYPE, set(), {"speed_limit", "name"})
        has_limit = obj.get("speed_limit") is not None
        limit = _number(obj, "speed_limit", 0.0, 1.0) if has_limit else None
        name = obj.get("name")
        if name is not None and not isinstance(name, str):
            raise InvalidMessage("name must be a string")
        return cls(speed_limit=limit, name=name)


@dataclass(frozen=True, slots=True)
class PingMsg(_Message):
    """A ping for link quality: t_ms is the page's clock, echoed back in `pong`."""

    TYPE: ClassVar[str] = "ping"
    t_ms: float

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> PingMsg:
        _fields(obj, cls.TYPE, {"t_ms"}, set())
        return cls(t_ms=_number(obj, "t_ms", -1e15, 1e15))


@dataclass(frozen=True, slots=True)
class StickMsg(_Message):
    """Continuous sticks (a gamepad or a joystick): every axis at once, each a fraction
    in [-1, 1] with `Command`'s signs (roll + left, pitch + forward, vz + up, yaw_rate +
    counter-clockwise), scaled by the speed limit. Held like a stroke on all three pads:
    resent at least 10 times a second or the dead man stops it; all zeros lets go.
    After a stop the sticks must come back to zero before they fly again.
    """

    TYPE: ClassVar[str] = "stick"
    roll: float
    pitch: float
    vz: float
    yaw_rate: float

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> StickMsg:
        axes = ("roll", "pitch", "vz", "yaw_rate")
        _fields(obj, cls.TYPE, set(axes), set())
        return cls(*(_number(obj, axis, -1.0, 1.0) for axis in axes))


class Toggle(enum.Enum):
    START = "start"
    STOP = "stop"


@dataclass(frozen=True, slots=True)
class OrbitMsg(_Message):
    """Circle the tracked target (start), or end the orbit and keep tracking (stop).

    speed_deg_s: angular speed around the target, (0, 45] (default 8). direction: "right" slides
    right in the camera view (counter-clockwise seen from above), "left" the other way.
    angle_deg: how far to go around, (0, 3600], or None for until stopped.
    framing_frac: frame the target at this box height (share of the image height,
    0.05-0.45) before circling; None: the server's default. radius_m: circle at this
    distance instead, 0.3-20 m (over the server's orbit radius limit is refused).
    """

    TYPE: ClassVar[str] = "orbit"
    action: Toggle
    speed_deg_s: float = DEFAULT_ORBIT_SPEED_DEG_S
    direction: OrbitDirection = OrbitDirection.RIGHT
    angle_deg: float | None = 360.0
    framing_frac: float | None = None
    radius_m: float | None = None

    def plan(self) -> OrbitPlan:
        try:
            return OrbitPlan(
                self.speed_deg_s,
                self.direction,
                self.angle_deg,
                framing_frac=self.framing_frac,
                radius_m=self.radius_m,
            )
        except ValueError as exc:
            raise InvalidMessage(str(exc)) from None

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> OrbitMsg:
        optional = {"speed_deg_s", "direction", "angle_deg", "framing_frac", "radius_m"}
        _fields(obj, cls.TYPE, {"action"}, optional)

        def maybe(key: str, lo: float, hi: float) -> float | None:
            return _number(obj, key, lo, hi) if obj.get(key) is not None else None

        message = cls(
            action=_enum(Toggle, obj, "action"),
            speed_deg_s=_number(obj, "speed_deg_s", 0.0, 45.0)
            if "speed_deg_s" in obj
            else DEFAULT_ORBIT_SPEED_DEG_S,
            direction=_enum(OrbitDirection, obj, "direction")
            if "direction" in obj
            else OrbitDirection.RIGHT,
            angle_deg=_number(obj, "angle_deg", 0.0, 3600.0)
            if obj.get("angle_deg") is not None
            else (None if "angle_deg" in obj else 360.0),
            framing_frac=maybe("framing_frac", 0.0, 1.0),
            radius_m=maybe("radius_m", 0.0, 1e3),
        )
        message.plan()
        return message


@dataclass(frozen=True, slots=True)
class CollectMsg(_Message):
    """Start collecting a dataset of the target (`label`, e.g. "soccer ball"), or stop.

    name: the collection's folder name (letters, digits, '.', '_', '-'); None lets the
    server make one from the label and the time.
    """

    TYPE: ClassVar[str] = "collect"
    action: Toggle
    label: str | None = None
    name: str | None = None

    def __post_init__(self) -> None:
        if self.action is Toggle.START and not (self.label and self.label.strip()):
            raise InvalidMessage("name the object to collect: give a label")
        for key in ("label", "name"):
            value = getattr(self, key)
            if value is not None and (len(value) > 100 or not value.isprintable()):
                raise InvalidMessage(f"{key} must be 1-100 printable characters")

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> CollectMsg:
        _fields(obj, cls.TYPE, {"action"}, {"label", "name"})
        for key in ("label", "name"):
            if obj.get(key) is not None and not isinstance(obj[key], str):
                raise InvalidMessage(f"{key} must be a string")
        return cls(_enum(Toggle, obj, "action"), obj.get("label"), obj.get("name"))


ClientMessage = (
    StrokeMsg | ButtonMsg | TargetMsg | SettingsMsg | PingMsg | OrbitMsg | CollectMsg | StickMsg
)

_CLIENT_TYPES: dict[str, Any] = {
    cls.TYPE: cls
    for cls in (
        StrokeMsg,
        ButtonMsg,
        TargetMsg,
        SettingsMsg,
        PingMsg,
        OrbitMsg,
        CollectMsg,
        StickMsg,
    )
}


def parse_client_message(text: str | bytes) -> ClientMessage:
    """Parse and validate one message from a browser.

    Raises:
        InvalidMessage: too large, not JSON, not an object, unknown type, or a field
            that is missing, unknown, of the wrong type or out of range.
    """
    if len(text) > MAX_MESSAGE_BYTES:
        raise InvalidMessage(f"message too large ({len(text)} bytes; at most {MAX_MESSAGE_BYTES})")
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError):
        raise InvalidMessage("message is not valid JSON") from None
    if not isinstance(obj, dict):
        raise InvalidMessage("message must be a JSON object")
    kind = obj.get("type")
    cls = _CLIENT_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        known = ", ".join(sorted(_CLIENT_TYPES))
        raise InvalidMessage(f"unknown message type {kind!r} (known: {known})")
    message: ClientMessage = cls.from_json(obj)
    return message


# --- server to browser ----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ClientInfo:
    client_id: str
    name: str


@dataclass(frozen=True, slots=True)
class HelloMsg(_Message):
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
class StateMsg(_Message):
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
class OverlayMsg(_Message):
    """The tracked box on one frame, for drawing over the video."""

    TYPE: ClassVar[str] = "overlay"
    frame_id: int
    box_px: BoxPx
    psr: float
    ok: bool


@dataclass(frozen=True, slots=True)
class EventMsg(_Message):
    """Something the user must see: code is stable for scripts, text is for people."""

    TYPE: ClassVar[str] = "event"
    level: EventLevel
    code: str
    text: str

    def __post_init__(self) -> None:
        if not self.code.replace("_", "").isalnum():
            raise ValueError(f"event code must be a word, got {self.code!r}")


@dataclass(frozen=True, slots=True)
class PongMsg(_Message):
    TYPE: ClassVar[str] = "pong"
    t_ms: float


ServerMessage = HelloMsg | StateMsg | OverlayMsg | EventMsg | PongMsg


def encode(message: ServerMessage | ClientMessage) -> str:
    """The message as compact JSON text."""
    return json.dumps(message.to_json(), separators=(",", ":"), allow_nan=False)
