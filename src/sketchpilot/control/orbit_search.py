"""Searching for a target lost during an orbit: where it was last seen.

When the tracker loses the target mid-orbit (it went behind something, or the tracker
slipped), circling on would carry the drone away from where the target is. The search
stops circling and, for `OrbitParams.search_s` seconds:

- turns back to the heading of the last frame that saw the target, so that the target,
  if still there, is where its last box was: exactly where the tracker's re-detection
  looks first;
- backs off `search_backoff_m` (0.3 m), which widens the view around the target;
- climbs or descends towards the target's last elevation (its height from the last
  frame's angle above the horizon and its estimated distance; the drone's own height
  when the distance is unknown).

A target lost again within a few degrees of where the orbit last went on after a search
has something in the way that the search cannot see round (a pole, a lamp): then the
search first *passes* it, circling on blind for `coast_s` with the orbit's last command,
and looks for the target on the other side.

Each frame meanwhile goes to the tracker, whose re-detection decides when the target is
found again (the flight then resumes the orbit); it is a pure function of the time and
the telemetry, like the autopilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.command import PartialCommand
from sketchpilot.drone.api import Telemetry
from sketchpilot.geometry import wrap_angle_rad

_YAW_GAIN = 1.2  # yaw command per radian of heading error
_YAW_MAX = 0.35
_CLIMB_GAIN = 1.0  # vz command per metre of height error
_CLIMB_MAX = 0.3
_BACKOFF_PITCH = 0.1


@dataclass(frozen=True, slots=True)
class LastSeen:
    """The last frame that saw the target.

    time_s: its time. heading_rad: the drone's heading then. elevation_rad: the
    target's angle above the horizon. altitude_m: the drone's height. range_m: the
    target's estimated distance (None when unknown).
    """

    time_s: float
    heading_rad: float
    elevation_rad: float
    altitude_m: float
    range_m: float | None

    @property
    def target_altitude_m(self) -> float:
        if self.range_m is None:
            return self.altitude_m
        return self.altitude_m + self.range_m * math.tan(self.elevation_rad)


class OrbitSearch:
    """The search's commands, from its start until `search_s` has passed."""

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
    ) -> None:
        self.last = last
        self.start_s = start_s
        self.search_s = search_s
        self.coast = coast
        self.coast_s = coast_s if coast is not None else 0.0
        self._backoff_m = backoff_m
        self._goal_altitude_m = min(max(last.target_altitude_m, min_altitude_m), max_altitude_m)
        self._backed_m = 0.0
        self._last_time_s: float | None = None

    @property
    def total_s(self) -> float:
        """The coast (if any) and the search after it."""
        return self.coast_s + self.search_s

    def left_s(self, now_s: float) -> float:
        return max(0.0, self.start_s + self.total_s - now_s)

    def over(self, now_s: float) -> bool:
        return now_s >= self.start_s + self.total_s

    @property
    def backed_off_m(self) -> float:
        return self._backed_m

    def command(self, telemetry: Telemetry | None) -> PartialCommand:
        """The search's command on every axis; hover until there is telemetry."""
        if telemetry is None:
            return PartialCommand(0.0, 0.0, 0.0, 0.0)
        if self.coast is not None and telemetry.time_s < self.start_s + self.coast_s:
            return self.coast
        last, self._last_time_s = self._last_time_s, telemetry.time_s
        if last is not None and 0 < telemetry.time_s - last < 0.5:
            self._backed_m += -telemetry.vx_m_s * (telemetry.time_s - last)
        heading_error = wrap_angle_rad(self.last.heading_rad - telemetry.yaw_rad)
        yaw_rate = min(max(_YAW_GAIN * heading_error, -_YAW_MAX), _YAW_MAX)
        pitch = -_BACKOFF_PITCH if self._backed_m < self._backoff_m else 0.0
        climb = _CLIMB_GAIN * (self._goal_altitude_m - telemetry.altitude_m)
        vz = min(max(climb, -_CLIMB_MAX), _CLIMB_MAX)
        return PartialCommand(0.0, pitch, vz, yaw_rate)
