"""What every WebSocket message is made of: the size limits, `InvalidMessage`, the
base class whose `to_json()` turns a message dataclass into JSON-ready values, and the
checks each `from_json` uses (fields, numbers in range, enums, points, boxes), each
raising `InvalidMessage` with what is wrong. The messages are in `client_messages.py`
(browser to server) and `messages.py` (server to browser).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import fields, is_dataclass
from typing import Any, ClassVar

from sketchpilot.errors import MalformedPacket
from sketchpilot.geometry import BoxPx

MAX_MESSAGE_BYTES = 64 * 1024
MAX_STROKE_POINTS = 256
MAX_TARGET_POINTS = 2048
MAX_NAME_CHARS = 32


class InvalidMessage(MalformedPacket):
    """A message from a browser that does not follow this schema."""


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


class Message:
    """`to_json()` for the message dataclasses: their fields, plus `type`."""

    __slots__ = ()
    TYPE: ClassVar[str]

    def to_json(self) -> dict[str, Any]:
        plain: dict[str, Any] = to_plain(self)
        return {"type": self.TYPE, **plain}


# --- validation -------------------------------------------------------------------


def check_fields(obj: Mapping[str, Any], kind: str, required: set[str], optional: set[str]) -> None:
    keys = set(obj) - {"type"}
    missing = required - keys
    if missing:
        raise InvalidMessage(f"{kind} message lacks {', '.join(sorted(missing))}")
    unknown = keys - required - optional
    if unknown:
        raise InvalidMessage(f"{kind} message has unknown field(s) {', '.join(sorted(unknown))}")


def number(obj: Mapping[str, Any], key: str, lo: float, hi: float) -> float:
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidMessage(f"{key} must be a number, got {type(value).__name__}")
    # Compared as they are: a JSON integer may have hundreds of digits, past any float.
    if not (lo <= value <= hi):  # NaN compares false too
        shown = repr(value) if isinstance(value, float) or abs(value) < 1e15 else "far more"
        raise InvalidMessage(f"{key} must be between {lo:g} and {hi:g}, got {shown}")
    return float(value)


def enum_value(cls: type[enum.Enum], obj: Mapping[str, Any], key: str) -> Any:
    value = obj[key]
    try:
        return cls(value)
    except ValueError:
        choices = ", ".join(str(m.value) for m in cls)
        raise InvalidMessage(f"{key} must be one of {choices}, got {value!r}") from None


def point_list(
    value: Any, key: str, max_points: int, bound: float
) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, list):
        raise InvalidMessage(f"{key} must be a list of [x, y] points")
    if len(value) > max_points:
        raise InvalidMessage(f"{key} has {len(value)} points; at most {max_points} are allowed")
    points: list[tuple[float, float]] = []
    for point in value:
        if not (isinstance(point, list) and len(point) == 2):
            raise InvalidMessage(f"each point of {key} must be [x, y], got {point!r}")
        pair = {"x": point[0], "y": point[1]}
        points.append((number(pair, "x", -bound, bound), number(pair, "y", -bound, bound)))
    return tuple(points)


def box_value(value: Any, key: str) -> BoxPx:
    if not (isinstance(value, list) and len(value) == 4):
        raise InvalidMessage(f"{key} must be [x, y, w, h] in pixels")
    named = dict(zip(("x", "y", "w", "h"), value, strict=True))
    x, y, w, h = (number(named, k, -1e6, 1e6) for k in ("x", "y", "w", "h"))
    if w <= 0 or h <= 0:
        raise InvalidMessage(f"{key} must have a positive width and height")
    return BoxPx(x, y, w, h)
