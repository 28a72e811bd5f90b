"""Searching for a target lost during an orbit: where it was last seen.

When the tracker loses the target mid-orbit (it went behind something, or the tracker
slipped), circling on would carry the drone away from where the target is. The search
stops circling and, for `OrbitParams.search_s` seconds:

- flies back to where the drone was when it last saw the target, and from there backs
  off `search_backoff_m` (0.3 m), which widens the view around the target. Where the
  drone is comes from its telemetry alone (`Odometer`: the body velocity turned by the
  heading, integrated), good over the few seconds of a search. A drone that stopped
  behind something (a vase beside the ball, a pole) would otherwise hover there, blind,
  until the search runs out: going back is what brings the target into view again;
- turns back to the heading of the last frame that saw the target, so that the target,
  if still there, is where its last box was: exactly where the tracker's re-detection
  looks first;
- climbs or descends towards the target's last elevation (its height from the last
  frame's angle above the horizon and its estimated distance; the drone's own height
  when the distance is unknown).

A target lost again within a few degrees of where the orbit last went on after a search
has something in the way that the search cannot see round: then the search first
*passes* it, circling on blind with the orbit's strafe, facing where the orbit's fence
placed the target, until it has gone `pass_rad` round the target or `coast_s` has
passed, and looks for the target on the other side: it turns towards where the target
should be (from the odometer and the target's last distance), hovering where the pass
ended. Finds during the pass do not count: behind the obstacle a tracker is likely to
take the obstacle for the target.

Each frame meanwhile goes to the tracker, whose re-detection decides when the target is
found again (the flight then resumes the orbit), counted only once the drone is back
where it saw the target (`ready`: on the way it crosses what hid the target, which a
tracker may take for it); a search it has not ended by the time the drone hovers where
the search goes (at once past an obstacle) starts it afresh (`OrbitWatch.reselect`)
where the orbit's fence says the target stands (before the fence is placed: on the box
it saw the target in there).
The search is a pure function of the time and the telemetry, like the autopilot.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from sketchpilot.command import PartialCommand
from sketchpilot.control.orbit_fence import OrbitFence
from sketchpilot.drone.api import Telemetry
from sketchpilot.geometry import BoxPx, wrap_angle_rad

_YAW_GAIN = 1.2  # yaw command per radian of heading error
_YAW_MAX = 0.35
_CLIMB_GAIN = 1.0  # vz command per metre of height error
_CLIMB_MAX = 0.3
_BACKOFF_PITCH = 0.1
# Flying back to a point: command per metre of distance, less per m/s of speed (so that
# the drone stops there rather than overshoots), at most _MOVE_MAX (0.24 m/s on the
# AR.Drone); within _ARRIVED_M the drone's own hover holds it.
_MOVE_GAIN = 0.5
_MOVE_DAMPING = 0.3
_MOVE_MAX = 0.12
_ARRIVED_M = 0.05
_SETTLED_RAD = math.radians(5.0)
# The longest a search's finds wait for the drone to be back where it saw the target.
ARRIVE_S = 4.0
# How long before the newest tracked frame the search trusts where the target was, and
# goes back to: a tracker holds on for up to a second after the target went behind
# something before it says lost (the filter tracker in the obstacle scene), and a drone
# circling at 8 deg/s coasts on a moment more; two seconds back, it saw the target for
# sure, from 0.25 m back along a 0.9 m orbit.
SEEN_BEFORE_LOSS_S = 2.0


class Odometer:
    """Where the drone is in the plane, from its telemetry alone: the body-frame velocity
    turned by the heading, integrated (metres, in a frame of its own, origin where it
    started). It drifts with the velocity's errors: trust it over seconds, not minutes.

    max_gap_s: a longer gap between two samples is not integrated across.
    """

    def __init__(self, max_gap_s: float = 0.5) -> None:
        self.x_m = 0.0
        self.y_m = 0.0
        self._max_gap_s = max_gap_s
        self._last_s: float | None = None

    @property
    def position_m(self) -> tuple[float, float]:
        return (self.x_m, self.y_m)

    def update(self, telemetry: Telemetry) -> tuple[float, float]:
        """Integrate up to this sample (an older or repeated sample adds nothing)."""
        last = self._last_s
        if last is not None and telemetry.time_s <= last:
            return self.position_m
        self._last_s = telemetry.time_s
        if last is not None and telemetry.time_s - last <= self._max_gap_s:
            dt_s = telemetry.time_s - last
            c, s = math.cos(telemetry.yaw_rad), math.sin(telemetry.yaw_rad)
            self.x_m += (c * telemetry.vx_m_s - s * telemetry.vy_m_s) * dt_s
            self.y_m += (s * telemetry.vx_m_s + c * telemetry.vy_m_s) * dt_s
        return self.position_m


@dataclass(frozen=True, slots=True)
class LastSeen:
    """The last frame that saw the target.

    time_s: its time. heading_rad: the drone's heading then. elevation_rad: the
    target's angle above the horizon. altitude_m: the drone's height. range_m: the
    target's estimated distance (None when unknown). position_m: the drone's (x, y)
    then, by its `Odometer` (None without one). box_px: the target's box in that frame.
    """

    time_s: float
    heading_rad: float
    elevation_rad: float
    altitude_m: float
    range_m: float | None
    position_m: tuple[float, float] | None = None
    box_px: BoxPx | None = None

    @property
    def target_altitude_m(self) -> float:
        if self.range_m is None:
            return self.altitude_m
        return self.altitude_m + self.range_m * math.tan(self.elevation_rad)

    @property
    def target_position_m(self) -> tuple[float, float] | None:
        """Where the target is in the odometer's plane (None: distance or position
        unknown); the target was centred, so it lay along the heading."""
        if self.position_m is None or self.range_m is None:
            return None
        ahead_m = self.range_m * math.cos(self.elevation_rad)
        x, y = self.position_m
        return (x + ahead_m * math.cos(self.heading_rad), y + ahead_m * math.sin(self.heading_rad))


class Sightings:
    """The tracked frames of the last seconds: where the target was, and where the drone
    was (its odometer), for a search after a loss."""

    def __init__(self, keep: int = 120) -> None:
        self._seen: deque[LastSeen] = deque(maxlen=keep)
        self.odometer = Odometer()

    def clear(self) -> None:
        """A new target: nothing seen yet (the odometer goes on: it has no target)."""
        self._seen.clear()

    def add(
        self,
        time_s: float,
        telemetry: Telemetry,
        elevation_rad: float,
        range_m: float | None,
        box_px: BoxPx | None = None,
    ) -> None:
        position = self.odometer.update(telemetry)
        seen = LastSeen(
            time_s,
            telemetry.yaw_rad,
            elevation_rad,
            telemetry.altitude_m,
            range_m,
            position,
            box_px,
        )
        self._seen.append(seen)

    def toward_since_newest_m(self) -> float:
        """How far the drone has flown towards the target (along the heading of the
        newest sighting, where the centred target lay) since that sighting, metres."""
        newest = self._seen[-1] if self._seen else None
        if newest is None or newest.position_m is None:
            return 0.0
        x, y = self.odometer.position_m
        dx, dy = x - newest.position_m[0], y - newest.position_m[1]
        return dx * math.cos(newest.heading_rad) + dy * math.sin(newest.heading_rad)

    @property
    def last(self) -> LastSeen | None:
        """Where the target was when last seen for sure: the frame SEEN_BEFORE_LOSS_S
        before the newest, or the oldest one kept."""
        newest = self._seen[-1] if self._seen else None
        for seen in reversed(self._seen):
            if newest is not None and newest.time_s - seen.time_s >= SEEN_BEFORE_LOSS_S:
                return seen
        return self._seen[0] if self._seen else None


class OrbitSearch:
    """The search's commands, from its start until `search_s` has passed.

    odometer: the drone's (the autopilot's `Sightings.odometer`, which the search goes
    on integrating); None: the search backs off without knowing where it is. fence: the
    orbit's (`orbit_fence`), which bounds the blind pass too.
    """

    def __init__(
        self,
        last: LastSeen,
        start_s: float,
        *,
        search_s: float,
        backoff_m: float,
        min_altitude_m: float,
        max_altitude_m: float,
        coast: PartialCommand | None = None,
        coast_s: float = 0.0,
        pass_rad: float = math.inf,
        odometer: Odometer | None = None,
        fence: OrbitFence | None = None,
    ) -> None:
        self.last = last
        self.start_s = start_s
        self.search_s = search_s
        self.coast = coast
        # The pass ends here at the latest, or once pass_rad has been flown round.
        self.coast_end_s = start_s + (coast_s if coast is not None else 0.0)
        self._pass_rad = pass_rad
        self._backoff_m = backoff_m
        self._goal_altitude_m = min(max(last.target_altitude_m, min_altitude_m), max_altitude_m)
        self._backed_m = 0.0
        self._last_time_s: float | None = None
        self._odometer = odometer if last.position_m is not None else None
        self._fence = fence
        self.goal_m: tuple[float, float] | None = None
        self._start_angle_rad: float | None = None
        # The angle round the target flown since the search began (back to where it was
        # seen: negative; past an obstacle: positive), in the heading's sense.
        self.turned_rad = 0.0
        self.reselected = False  # the tracker was started afresh (`OrbitWatch.reselect`)
        self._heading_goal_rad: float | None = None
        self._arrived = odometer is None or last.position_m is None

    @property
    def total_s(self) -> float:
        """The pass (if any) and the search after it."""
        return self.coast_end_s - self.start_s + self.search_s

    def coasting(self, time_s: float) -> bool:
        """Still passing the obstacle, blind."""
        return self.coast is not None and time_s < self.coast_end_s

    def left_s(self, now_s: float) -> float:
        return max(0.0, self.start_s + self.total_s - now_s)

    def over(self, now_s: float) -> bool:
        return now_s >= self.start_s + self.total_s

    @property
    def backed_off_m(self) -> float:
        return self._backed_m

    @property
    def backoff_m(self) -> float:
        """How far from where it saw the target the search hovers, metres."""
        return self._backoff_m

    def ready(self, time_s: float) -> bool:
        """Whether a find counts yet: on the way back to where the target was seen the
        drone crosses what hid it, which a tracker may take for the target; so not before
        it is back there (`ARRIVE_S` at most); past an obstacle, once the pass is over."""
        if self.coast is not None:
            return not self.coasting(time_s)
        return self._arrived or time_s >= self.start_s + ARRIVE_S

    def settled(self, telemetry: Telemetry) -> bool:
        """Where the search hovers, facing the way it turns to: back where the target
        was last seen from (the drone sees what it saw then); past the obstacle, at once
        (the pass faced the target, where it is in the image follows from where the
        drone is, and every degree the drone drifts on while it stops is a side not
        photographed)."""
        if self.coast is not None:
            return not self.coasting(telemetry.time_s)
        if self.goal_m is None or self._odometer is None or self._heading_goal_rad is None:
            return False
        here = self._odometer.position_m
        heading_error = wrap_angle_rad(self._heading_goal_rad - telemetry.yaw_rad)
        return math.dist(here, self.goal_m) < 2 * _ARRIVED_M and abs(heading_error) < _SETTLED_RAD

    def command(self, telemetry: Telemetry | None) -> PartialCommand:
        """The search's command on every axis; hover until there is telemetry."""
        if telemetry is None:
            return PartialCommand(0.0, 0.0, 0.0, 0.0)
        here = None if self._odometer is None else self._odometer.update(telemetry)
        self._turn(here, telemetry.yaw_rad)
        if self.coasting(telemetry.time_s) and abs(self.turned_rad) >= self._pass_rad:
            self.coast_end_s = telemetry.time_s  # past it: the search begins
        if self.coast is not None and self.coasting(telemetry.time_s):
            return self._coast(self.coast, here, telemetry.yaw_rad)
        climb = _CLIMB_GAIN * (self._goal_altitude_m - telemetry.altitude_m)
        vz = min(max(climb, -_CLIMB_MAX), _CLIMB_MAX)
        heading_rad = self.last.heading_rad
        target = self.last.target_position_m
        if here is not None and target is not None and self.coast is not None:
            # Past the obstacle the heading of the last sighting is out of date.
            heading_rad = math.atan2(target[1] - here[1], target[0] - here[0])
        self._heading_goal_rad = heading_rad
        self._arrived = self._arrived or self.settled(telemetry)
        heading_error = wrap_angle_rad(heading_rad - telemetry.yaw_rad)
        yaw_rate = min(max(_YAW_GAIN * heading_error, -_YAW_MAX), _YAW_MAX)
        if here is None:
            return PartialCommand(0.0, self._back_off(telemetry), vz, yaw_rate)
        if self.goal_m is None:
            self.goal_m = self._goal(here, heading_rad)
        roll, pitch = self._fly_to(self.goal_m, here, telemetry)
        return PartialCommand(roll, pitch, vz, yaw_rate)

    def _coast(
        self, coast: PartialCommand, here: tuple[float, float] | None, yaw_rad: float
    ) -> PartialCommand:
        """The blind pass: the orbit's strafe, facing where the fence placed the target
        (the circling's yaw rate, where it was not placed), inside the fence's band."""
        target = None if self._fence is None else self._fence.target_m
        if here is None or self._fence is None or target is None:
            return coast
        towards = math.atan2(target[1] - here[1], target[0] - here[0])
        error = wrap_angle_rad(towards - yaw_rad)
        yaw_rate = min(max(_YAW_GAIN * error, -_YAW_MAX), _YAW_MAX)
        roll, pitch = coast.roll or 0.0, 0.0
        push = self._fence.push(here, yaw_rad)
        if push is not None:
            roll, pitch = roll + push[0], push[1]
        return PartialCommand(roll, pitch, coast.vz, yaw_rate)

    def _turn(self, here: tuple[float, float] | None, yaw_rad: float) -> None:
        """turned_rad: the drone's azimuth round where the fence placed the target (a
        gust that turns it on the spot flies nothing round it); else the heading's turn."""
        target = None if self._fence is None else self._fence.target_m
        angle = yaw_rad
        if here is not None and target is not None:
            angle = math.atan2(here[1] - target[1], here[0] - target[0])
        if self._start_angle_rad is None:
            self._start_angle_rad = angle
        self.turned_rad = wrap_angle_rad(angle - self._start_angle_rad)

    def _goal(self, here: tuple[float, float], heading_rad: float) -> tuple[float, float]:
        """Where the search hovers: where the target was last seen from (or, after a
        pass, where the pass ended), backed off from the target."""
        x, y = here if self.coast is not None else (self.last.position_m or here)
        back = self._backoff_m
        return (x - back * math.cos(heading_rad), y - back * math.sin(heading_rad))

    def _back_off(self, telemetry: Telemetry) -> float:
        """Without an odometer: pitch back until backoff_m has been flown."""
        last, self._last_time_s = self._last_time_s, telemetry.time_s
        if last is not None and 0 < telemetry.time_s - last < 0.5:
            self._backed_m += -telemetry.vx_m_s * (telemetry.time_s - last)
        return -_BACKOFF_PITCH if self._backed_m < self._backoff_m else 0.0

    @staticmethod
    def _fly_to(
        goal: tuple[float, float], here: tuple[float, float], telemetry: Telemetry
    ) -> tuple[float, float]:
        """(roll, pitch) towards goal: roll > 0 flies left, pitch > 0 forward."""
        ex, ey = goal[0] - here[0], goal[1] - here[1]
        if math.hypot(ex, ey) < _ARRIVED_M:
            return 0.0, 0.0
        c, s = math.cos(telemetry.yaw_rad), math.sin(telemetry.yaw_rad)
        forward_m, left_m = c * ex + s * ey, -s * ex + c * ey

        def axis(error_m: float, speed_m_s: float) -> float:
            value = _MOVE_GAIN * error_m - _MOVE_DAMPING * speed_m_s
            return min(max(value, -_MOVE_MAX), _MOVE_MAX)

        return axis(left_m, telemetry.vy_m_s), axis(forward_m, telemetry.vx_m_s)
