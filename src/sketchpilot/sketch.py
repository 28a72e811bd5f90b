"""Stroke to command: the paper's sketch-based control paradigm, as pure functions.

There are three pads. A stroke is read from its first point to its latest point, in
pad-normalised coordinates: (x / pad width, y / pad height), origin at the pad's
top-left corner, y down, so the pad spans [0, 1] on both axes (a pointer held outside
the pad gives values beyond that; up to `MAX_COORD` either side is accepted).

- translate (a square): the stroke's direction, snapped to the nearest of 8 directions
  (up = forward, right = move right, and the diagonals), sets roll and pitch.
- yaw (a horizontal strip): right turns right (clockwise seen from above), left turns
  left; only the horizontal part of the stroke counts.
- altitude (a vertical strip): up climbs, down descends; only the vertical part counts.

The stroke's length divided by the pad's size (so, its length in pad-normalised units,
at most 1) sets the speed; strokes shorter than the dead zone are jitter and mean
hover; the speed limit caps the result. Signs follow `sketchpilot.command` (REP-103).

The same maths lives in `web/static/js/sketch.js`; both are checked against one file of
test vectors.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from sketchpilot.command import Axis, Command

MAX_COORD = 10.0
_DIAGONAL = math.sqrt(0.5)

# The 8 snapped directions, counter-clockwise from "right", as (right, up) unit vectors.
DIRECTIONS: tuple[tuple[float, float], ...] = (
    (1.0, 0.0),
    (_DIAGONAL, _DIAGONAL),
    (0.0, 1.0),
    (-_DIAGONAL, _DIAGONAL),
    (-1.0, 0.0),
    (-_DIAGONAL, -_DIAGONAL),
    (0.0, -1.0),
    (_DIAGONAL, -_DIAGONAL),
)


class Pad(enum.Enum):
    """The three sketch pads."""

    TRANSLATE = "translate"
    YAW = "yaw"
    ALTITUDE = "altitude"

    @property
    def axes(self) -> frozenset[Axis]:
        """The `Command` axes this pad commands."""
        return _PAD_AXES[self]


_PAD_AXES: dict[Pad, frozenset[Axis]] = {
    Pad.TRANSLATE: frozenset({Axis.ROLL, Axis.PITCH}),
    Pad.YAW: frozenset({Axis.YAW_RATE}),
    Pad.ALTITUDE: frozenset({Axis.VZ}),
}


@dataclass(frozen=True, slots=True)
class SketchParams:
    """Tuning of the stroke mapping.

    dead_zone: strokes shorter than this (pad-normalised length, [0, 0.5)) mean hover.
    """

    dead_zone: float = 0.05

    def __post_init__(self) -> None:
        if not (isinstance(self.dead_zone, (int, float)) and 0.0 <= self.dead_zone < 0.5):
            raise ValueError(f"dead_zone must be in [0, 0.5), got {self.dead_zone!r}")


def _check_point(name: str, point: tuple[float, float]) -> tuple[float, float]:
    if len(point) != 2:
        raise ValueError(f"{name} must be an (x, y) pair, got {point!r}")
    for value in point:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} coordinates must be numbers, got {point!r}")
        if not math.isfinite(value) or abs(value) > MAX_COORD:
            raise ValueError(
                f"{name} coordinates must be finite and within ±{MAX_COORD:g} pad sizes, "
                f"got {point!r}"
            )
    return float(point[0]), float(point[1])


def check_speed_limit(speed_limit: float) -> float:
    """The speed limit as a float in [0, 1].

    Raises:
        ValueError: not a number, or outside [0, 1].
    """
    if isinstance(speed_limit, bool) or not isinstance(speed_limit, (int, float)):
        raise ValueError(f"speed limit must be a number, got {speed_limit!r}")
    if not (math.isfinite(speed_limit) and 0.0 <= speed_limit <= 1.0):
        raise ValueError(f"speed limit must be between 0 and 1, got {speed_limit!r}")
    return float(speed_limit)


def snap_direction(dx: float, dy: float) -> int:
    """Index into `DIRECTIONS` of the direction nearest to the screen vector (dx, dy).

    dy is screen-down positive. Exact ties (22.5 degrees off an axis) round
    counter-clockwise, identically in Python and JavaScript.
    """
    angle = math.atan2(-dy, dx)
    return math.floor(angle / (math.pi / 4) + 0.5) % 8


def stroke_speed(length: float, speed_limit: float, params: SketchParams) -> float:
    """Speed fraction in [0, speed_limit] for a stroke of pad-normalised `length`."""
    if length < params.dead_zone:
        return 0.0
    return min(length, 1.0, speed_limit)


def stroke_command(
    pad: Pad,
    start: tuple[float, float],
    end: tuple[float, float],
    speed_limit: float,
    params: SketchParams | None = None,
) -> Command:
    """The command for a stroke on `pad` from `start` to `end` (pad-normalised points).

    Only the pad's own axes (`pad.axes`) are non-zero.

    Raises:
        ValueError: a point is not a finite pair within ±MAX_COORD, or the speed limit
            is outside [0, 1].
    """
    params = params or SketchParams()
    sx, sy = _check_point("stroke start", start)
    ex, ey = _check_point("stroke end", end)
    limit = check_speed_limit(speed_limit)
    dx, dy = ex - sx, ey - sy
    if pad is Pad.TRANSLATE:
        speed = stroke_speed(math.hypot(dx, dy), limit, params)
        if speed == 0.0:
            return Command.hover()
        right, up = DIRECTIONS[snap_direction(dx, dy)]
        # +pitch is forward (screen up); +roll is left, so a rightward stroke is -roll.
        return Command(roll=_exact(-right * speed), pitch=_exact(up * speed))
    if pad is Pad.YAW:
        speed = stroke_speed(abs(dx), limit, params)
        # Counter-clockwise is positive: a stroke to the right turns clockwise.
        return Command(yaw_rate=-math.copysign(speed, dx) if speed else 0.0)
    if pad is Pad.ALTITUDE:
        speed = stroke_speed(abs(dy), limit, params)
        return Command(vz=-math.copysign(speed, dy) if speed else 0.0)
    raise ValueError(f"unknown pad {pad!r}")


def _exact(value: float) -> float:
    # -0.0 and 1e-17 residues would make the JSON test vectors differ between languages.
    return 0.0 if abs(value) < 1e-12 else value
