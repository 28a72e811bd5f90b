"""Relative moves (``forward 50``, ``cw 90``...) flown on the simulator's ground truth.

Pure: `parse_move` checks a command against the SDK 2.0 ranges, and `RelativeMove`
turns each new pose into the Command that flies towards the goal, or None once there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.command import Command
from sketchpilot.geometry import Pose, wrap_angle_rad

# SDK 2.0 ranges: distances 20-500 cm, turns 1-360 degrees.
MOVE_MIN_CM, MOVE_MAX_CM = 20, 500
TURN_MIN_DEG, TURN_MAX_DEG = 1, 360
# Body-frame (FLU) direction of each move verb.
MOVE_DIRECTIONS = {
    "forward": (1.0, 0.0, 0.0),
    "back": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "up": (0.0, 0.0, 1.0),
    "down": (0.0, 0.0, -1.0),
}
TURNS = ("cw", "ccw")
# Close enough to call the move done.
_ARRIVED_M = 0.05
_ARRIVED_RAD = math.radians(3)
_KP_HORIZONTAL = 0.8
_KP_VERTICAL = 1.5
_KP_YAW = 1.5


@dataclass(frozen=True, slots=True)
class MoveRequest:
    """A relative move in SI: body-frame offset (FLU, metres) and a turn (ccw +)."""

    offset_m: tuple[float, float, float]
    turn_rad: float


def parse_move(verb: str, args: list[str]) -> MoveRequest | str:
    """The move a command asks for, or the reply a Tello gives to a bad one."""
    if len(args) != 1:
        return "error"
    try:
        amount = int(args[0])
    except ValueError:
        return "error"
    if verb in TURNS:
        if not TURN_MIN_DEG <= amount <= TURN_MAX_DEG:
            return "out of range"
        return MoveRequest((0.0, 0.0, 0.0), math.radians(amount) * (-1 if verb == "cw" else 1))
    if not MOVE_MIN_CM <= amount <= MOVE_MAX_CM:
        return "out of range"
    ax, ay, az = MOVE_DIRECTIONS[verb]
    return MoveRequest((ax * amount / 100, ay * amount / 100, az * amount / 100), 0.0)


class RelativeMove:
    """Flies `request` from `start` with proportional control, within `speed_fraction`
    of full stick horizontally (the ``speed`` setting over its 100 cm/s maximum)."""

    def __init__(self, start: Pose, request: MoveRequest, speed_fraction: float) -> None:
        cos_y, sin_y = math.cos(start.yaw_rad), math.sin(start.yaw_rad)
        dx, dy, dz = request.offset_m
        self.goal = Pose(
            start.x_m + cos_y * dx - sin_y * dy,
            start.y_m + sin_y * dx + cos_y * dy,
            start.z_m + dz,
            wrap_angle_rad(start.yaw_rad + request.turn_rad),
        )
        self._turn_rad = request.turn_rad
        # The turn so far, summed step by step so that a 360 degree turn goes all round.
        self._turned_rad = 0.0
        self._last_yaw_rad = start.yaw_rad
        self._limit = min(1.0, max(0.0, speed_fraction))

    def update(self, pose: Pose) -> Command | None:
        """The command for this pose, or None once the goal is reached."""
        self._turned_rad += wrap_angle_rad(pose.yaw_rad - self._last_yaw_rad)
        self._last_yaw_rad = pose.yaw_rad
        ex, ey, ez = self.goal.x_m - pose.x_m, self.goal.y_m - pose.y_m, self.goal.z_m - pose.z_m
        eyaw = self._turn_rad - self._turned_rad
        if math.hypot(ex, ey, ez) < _ARRIVED_M and abs(eyaw) < _ARRIVED_RAD:
            return None
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        forward, left = c * ex + s * ey, -s * ex + c * ey
        limit = self._limit
        return Command.clamped(
            roll=max(-limit, min(limit, _KP_HORIZONTAL * left)),
            pitch=max(-limit, min(limit, _KP_HORIZONTAL * forward)),
            vz=_KP_VERTICAL * ez,
            yaw_rate=_KP_YAW * eyaw,
        )
