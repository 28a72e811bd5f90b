"""The messages from the browser to the server, and `parse_client_message`.

`stroke`, `button`, `target`, `settings`, `ping`, for semi-autonomous flight `orbit`
and `collect`, and `stick` (continuous sticks). Each `from_json(obj)` validates
everything and raises `InvalidMessage` (`wire.py`); `web/static/js/socket.js` builds
the same fields, units included.
"""

from __future__ import annotations

import enum
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from sketchpilot.control.autopilot import DEFAULT_ORBIT_SPEED_DEG_S, OrbitDirection, OrbitPlan
from sketchpilot.geometry import BoxPx
from sketchpilot.sketch import MAX_COORD, Pad, check_speed_limit
from sketchpilot.web.wire import (
    MAX_MESSAGE_BYTES,
    MAX_NAME_CHARS,
    MAX_STROKE_POINTS,
    MAX_TARGET_POINTS,
    InvalidMessage,
    Message,
    box_value,
    check_fields,
    enum_value,
    number,
    point_list,
)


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


@dataclass(frozen=True, slots=True)
class StrokeMsg(Message):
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
        check_fields(obj, cls.TYPE, {"pad", "phase", "points"}, set())
        return cls(
            pad=enum_value(Pad, obj, "pad"),
            phase=enum_value(StrokePhase, obj, "phase"),
            points=point_list(obj["points"], "points", MAX_STROKE_POINTS, MAX_COORD),
        )


@dataclass(frozen=True, slots=True)
class ButtonMsg(Message):
    TYPE: ClassVar[str] = "button"
    action: Action

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> ButtonMsg:
        check_fields(obj, cls.TYPE, {"action"}, set())
        return cls(action=enum_value(Action, obj, "action"))


@dataclass(frozen=True, slots=True)
class TargetMsg(Message):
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
        check_fields(obj, cls.TYPE, set(), {"box_px", "points_px"})
        box = box_value(obj["box_px"], "box_px") if obj.get("box_px") is not None else None
        points = None
        if obj.get("points_px") is not None:
            points = point_list(obj["points_px"], "points_px", MAX_TARGET_POINTS, 1e6)
        return cls(box_px=box, points_px=points)


@dataclass(frozen=True, slots=True)
class SettingsMsg(Message):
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
        check_fields(obj, cls.TYPE, set(), {"speed_limit", "name"})
        has_limit = obj.get("speed_limit") is not None
        limit = number(obj, "speed_limit", 0.0, 1.0) if has_limit else None
        name = obj.get("name")
        if name is not None and not isinstance(name, str):
            raise InvalidMessage("name must be a string")
        return cls(speed_limit=limit, name=name)


@dataclass(frozen=True, slots=True)
class PingMsg(Message):
    """A ping for link quality: t_ms is the page's clock, echoed back in `pong`."""

    TYPE: ClassVar[str] = "ping"
    t_ms: float

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> PingMsg:
        check_fields(obj, cls.TYPE, {"t_ms"}, set())
        return cls(t_ms=number(obj, "t_ms", -1e15, 1e15))


@dataclass(frozen=True, slots=True)
class StickMsg(Message):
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
        check_fields(obj, cls.TYPE, set(axes), set())
        return cls(*(number(obj, axis, -1.0, 1.0) for axis in axes))


class Toggle(enum.Enum):
    START = "start"
    STOP = "stop"


@dataclass(frozen=True, slots=True)
class OrbitMsg(Message):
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
        check_fields(obj, cls.TYPE, {"action"}, optional)

        def maybe(key: str, lo: float, hi: float) -> float | None:
            return number(obj, key, lo, hi) if obj.get(key) is not None else None

        message = cls(
            action=enum_value(Toggle, obj, "action"),
            speed_deg_s=number(obj, "speed_deg_s", 0.0, 45.0)
            if "speed_deg_s" in obj
            else DEFAULT_ORBIT_SPEED_DEG_S,
            direction=enum_value(OrbitDirection, obj, "direction")
            if "direction" in obj
            else OrbitDirection.RIGHT,
            angle_deg=number(obj, "angle_deg", 0.0, 3600.0)
            if obj.get("angle_deg") is not None
            else (None if "angle_deg" in obj else 360.0),
            framing_frac=maybe("framing_frac", 0.0, 1.0),
            radius_m=maybe("radius_m", 0.0, 1e3),
        )
        message.plan()
        return message


@dataclass(frozen=True, slots=True)
class CollectMsg(Message):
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
        check_fields(obj, cls.TYPE, {"action"}, {"label", "name"})
        for key in ("label", "name"):
            if obj.get(key) is not None and not isinstance(obj[key], str):
                raise InvalidMessage(f"{key} must be a string")
        return cls(enum_value(Toggle, obj, "action"), obj.get("label"), obj.get("name"))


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
    except RecursionError:
        raise InvalidMessage("message is nested too deeply") from None
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise InvalidMessage("message is not valid JSON") from None
    except ValueError:  # an integer of more digits than Python converts
        raise InvalidMessage("a number in the message has too many digits") from None
    if not isinstance(obj, dict):
        raise InvalidMessage("message must be a JSON object")
    kind = obj.get("type")
    cls = _CLIENT_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        known = ", ".join(sorted(_CLIENT_TYPES))
        raise InvalidMessage(f"unknown message type {kind!r} (known: {known})")
    message: ClientMessage = cls.from_json(obj)
    return message
