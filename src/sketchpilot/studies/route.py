"""Where a simulated participant is heading, and how far off they think they are.

A `Goal` is either a place in the room (a waypoint, the landing spot, the start, or
the spot in front of a target on the side the task names) or an object to face. Its
`errors` are what the person reads off the page for each stick axis, signed so that
a positive error wants a positive stick (forward, right, up, turn right), each with
the size the person calls good enough. The pilots share them.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass

from .cockpit import Cockpit, PilotError, View
from .person import Eyes
from .study import Target, TargetKind

# Heights a participant flies at: an object's own, within the room's safe band.
_LOW_M, _HIGH_M = 0.8, 2.3
_CRUISE_M = 1.1
# Stand this much further back than the target distance before turning to face it.
_STAGE_BACK_M = 0.7
# Do not fly towards a place while it is further off the nose than this.
_AIM_RAD = 0.35
# A person reads the image's offsets as angles with the camera's field of view.
_CAMERA_HFOV_RAD = math.radians(80.0)


class Axis(enum.Enum):
    """A stick axis, as the person thinks of it (index into the novice's sticks)."""

    FORWARD = 0
    RIGHT = 1
    UP = 2
    TURN = 3


def wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def fly_height(z_m: float) -> float:
    """The height to fly at to see something at height z_m, within the room's limits."""
    return min(_HIGH_M, max(_LOW_M, z_m))


async def take_off(cockpit: Cockpit) -> View:
    """Press take off and wait until the drone flies."""
    cockpit.button("takeoff")
    for _ in range(int(20 / cockpit.period_s)):
        view = await cockpit.tick()
        if view.drone_state in ("hovering", "flying"):
            return view
        if view.drone_state in ("crashed", "emergency"):
            break
    raise PilotError(f"the drone did not take off (it is {cockpit.view().drone_state})")


async def land_here(cockpit: Cockpit, index: int | None) -> View:
    """Let go, press land, and wait on the ground until the landing counts (the study
    panel says so), or a moment after touching down when there is no panel."""
    cockpit.release()
    cockpit.button("land")
    down_s = 0.0
    while True:
        view = await cockpit.tick()
        down_s = down_s + cockpit.period_s if view.drone_state == "landed" else 0.0
        if view.finished(index, down_s >= 1.5) or down_s >= 5.0:
            return view


@dataclass(frozen=True, slots=True)
class Goal:
    """A place (x_m, y_m, z_m; within radius_m), or an object to face (obj, at
    distance_m, from approach_deg when set); orbit: circle the object."""

    x_m: float = 0.0
    y_m: float = 0.0
    z_m: float = _CRUISE_M
    radius_m: float = 0.3
    obj: str | None = None
    distance_m: float = 1.0
    distance_tolerance_m: float = 0.3
    centre_tolerance: float = 0.15
    approach_deg: float | None = None
    approach_tolerance_deg: float = 35.0
    orbit: bool = False

    def closer(self) -> Goal:
        """The same goal, 10% nearer to its object (not under 0.5 m): what a person
        does when the panel does not count a target that looks right to them."""
        return dataclasses.replace(self, distance_m=max(0.5, 0.9 * self.distance_m))

    def arrived(self, view: View) -> bool:
        """At a place goal: within its radius horizontally, at its height."""
        pose = view.pose
        if pose is None or self.obj is not None:
            return False
        near = math.hypot(self.x_m - pose[0], self.y_m - pose[1]) <= self.radius_m
        return near and abs(self.z_m - pose[2]) <= 0.15

    def errors(self, view: View, eyes: Eyes) -> dict[Axis, tuple[float, float]] | None:
        """(error, good enough) per axis, or None when the page shows no position."""
        pose = view.pose
        if pose is None:
            return None
        x, y, z, yaw = pose
        if self.obj is None:
            dx, dy = self.x_m - x, self.y_m - y
            distance = math.hypot(dx, dy)
            heading = wrap(math.atan2(dy, dx) - yaw) if distance > self.radius_m else 0.0
            ahead = distance * math.cos(heading) if abs(heading) < _AIM_RAD else 0.0
            return {
                Axis.TURN: (-heading, 0.15),
                Axis.FORWARD: (ahead, self.radius_m),
                Axis.UP: (self.z_m - z, 0.15),
            }
        if view.truth is None:
            return None
        obj = view.truth.object(self.obj)
        seen = view.seen(self.obj)
        if seen is None or seen.box_px is None:
            # Out of view: turn to where the person knows it is, at its height.
            heading = wrap(obj.bearing_rad - yaw)
            return {Axis.TURN: (-heading, 0.1), Axis.UP: (fly_height(obj.position_m[2]) - z, 0.15)}
        off_x, off_y = view.offset(seen.box_px)
        judged_m = eyes.distance_m(seen.distance_m)
        hfov = _CAMERA_HFOV_RAD
        errors = {
            Axis.TURN: (off_x * hfov, self.centre_tolerance * hfov * 0.5),
            Axis.UP: (-off_y * judged_m, self.centre_tolerance * judged_m * 0.5),
            Axis.FORWARD: (
                judged_m - self.distance_m if abs(off_x) < 0.2 else 0.0,
                self.distance_tolerance_m * 0.5,
            ),
        }
        if self.approach_deg is not None:
            around = obj.bearing_rad + math.pi
            arc_m = wrap(math.radians(self.approach_deg) - around) * judged_m
            errors[Axis.RIGHT] = (arc_m, math.radians(self.approach_tolerance_deg) * 0.5)
        return errors


def face_goal(target: Target) -> Goal:
    """Face a FACE target's object at its distance (from its side, if it names one)."""
    assert target.kind is TargetKind.FACE and target.object is not None
    return Goal(
        obj=target.object,
        distance_m=target.distance_m,
        distance_tolerance_m=target.distance_tolerance_m,
        centre_tolerance=target.centre_tolerance,
        approach_deg=target.approach_deg,
        approach_tolerance_deg=target.approach_tolerance_deg,
    )


def place_goal(target: Target, view: View, start_xy_m: tuple[float, float]) -> Goal:
    """The place a target sends the person to: a waypoint, the landing spot, the start,
    or for a FACE target the spot a little further back than its distance on its side
    (straight back towards the drone when it names no side), at the object's height."""
    if target.kind is TargetKind.RETURN:
        return Goal(start_xy_m[0], start_xy_m[1], _CRUISE_M, radius_m=0.25)
    if target.kind in (TargetKind.WAYPOINT, TargetKind.LAND):
        assert target.x_m is not None and target.y_m is not None
        return Goal(target.x_m, target.y_m, _CRUISE_M, radius_m=0.5 * target.radius_m)
    assert target.object is not None
    if view.truth is None or view.pose is None:
        raise PilotError("the camera shows nothing yet")
    ox, oy, oz = view.truth.object(target.object).position_m
    if target.approach_deg is not None:
        side = math.radians(target.approach_deg)
    else:
        side = math.atan2(view.pose[1] - oy, view.pose[0] - ox)
    back = target.distance_m + _STAGE_BACK_M
    return Goal(ox + back * math.cos(side), oy + back * math.sin(side), fly_height(oz), 0.4)
