"""A fence round the orbit: where the target stands, and how far from it the drone flies.

The circling holds its distance from the target's box alone. A tracker that slides off
the target (onto a vase in front of it, onto the wall behind a loosely drawn box) then
leads the drone wherever it goes: into the furniture, or out to a wall. The fence
does not trust the box. In the first seconds of circling, with the tracker still on the
target, it places the target in the plane of the drone's odometer: ahead along the
target's bearing, at the radius the circling measures (sideways speed / turn rate,
which is the drone centre's distance, camera offset included), averaged over
`learn_s`. From then on the drone's centre is kept within `band_m` of that radius (and
never nearer than `min_radius_m`, never further than the orbit's radius limit), whatever
the box says: outside the band the fence flies the drone straight back towards it.

It also says whether a tracked box can be the target at all (`plausible`): a box whose
bearing points more than `max_bearing_error_deg` away from where the target stands is
on something else; and where in the image the target should be now (`expected_box`),
for a search past an obstacle whose tracker cannot find it again by itself. Pure, like
the rest of the orbit; the odometer drifts on a real drone, so the band and the bearing
limit are loose (a quarter metre, 15 degrees).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.checks import check_range
from sketchpilot.geometry import BoxPx, wrap_angle_rad


@dataclass(frozen=True, slots=True)
class FenceParams:
    """learn_s: seconds of measured circling averaged to place the target, > 0.
    band_m: how far the drone's centre may stray from the learnt radius, > 0.
    min_radius_m: never nearer the target than this (the drone's centre), >= 0.
    gain: command per metre outside the band; max_command: at most this (fractions).
    max_bearing_error_deg: a box this far off the target's bearing is not the target.

    Raises:
        ValueError: a value out of its range.
    """

    learn_s: float = 3.0
    band_m: float = 0.25
    min_radius_m: float = 0.45
    gain: float = 0.8
    max_command: float = 0.2
    max_bearing_error_deg: float = 15.0

    def __post_init__(self) -> None:
        check_range("learn_s", self.learn_s, 1e-3, 60.0)
        check_range("band_m", self.band_m, 1e-3, 5.0)
        check_range("min_radius_m", self.min_radius_m, 0.0, 20.0)
        check_range("gain", self.gain, 0.0, 10.0)
        check_range("max_command", self.max_command, 0.0, 1.0)
        check_range("max_bearing_error_deg", self.max_bearing_error_deg, 1.0, 180.0)


class OrbitFence:
    """The target's place and the band round it, for one orbit (see the module
    docstring). max_radius_m: the orbit's radius limit, the band's outer bound."""

    def __init__(self, params: FenceParams, max_radius_m: float) -> None:
        self.params = params
        self._max_radius_m = max_radius_m
        self._sum_x = self._sum_y = self._sum_r = self._sum_h = self._learnt_s = 0.0
        self.target_m: tuple[float, float] | None = None
        self.radius_m: float | None = None
        self.box_height_px = 0.0

    def learn(
        self,
        dt_s: float,
        here_m: tuple[float, float],
        bearing_rad: float,
        radius_m: float | None,
        box_height_px: float = 0.0,
    ) -> None:
        """One tracked frame of circling: the drone's place, the target's bearing from
        it, the radius the circling measures (None: not yet) and the box's height."""
        if self.target_m is not None or radius_m is None or dt_s <= 0:
            return
        self._sum_x += dt_s * (here_m[0] + radius_m * math.cos(bearing_rad))
        self._sum_y += dt_s * (here_m[1] + radius_m * math.sin(bearing_rad))
        self._sum_r += dt_s * radius_m
        self._sum_h += dt_s * box_height_px
        self._learnt_s += dt_s
        if self._learnt_s >= self.params.learn_s:
            n = self._learnt_s
            self.target_m = (self._sum_x / n, self._sum_y / n)
            self.radius_m = self._sum_r / n
            self.box_height_px = self._sum_h / n

    def distance_m(self, here_m: tuple[float, float]) -> float | None:
        """The drone centre's distance from the target's place (None: not placed)."""
        return None if self.target_m is None else math.dist(here_m, self.target_m)

    def push(self, here_m: tuple[float, float], yaw_rad: float) -> tuple[float, float] | None:
        """(roll, pitch) that bring the drone back into the band, or None inside it."""
        target, radius = self.target_m, self.radius_m
        if target is None or radius is None:
            return None
        p = self.params
        distance = math.dist(here_m, target)
        inner = max(p.min_radius_m, radius - p.band_m)
        outer = min(self._max_radius_m, radius + p.band_m)
        if distance > outer:
            error_m = distance - outer  # towards the target
        elif distance < inner:
            error_m = distance - inner  # away from it
        else:
            return None
        if distance <= 1e-6:
            return None
        ux, uy = (target[0] - here_m[0]) / distance, (target[1] - here_m[1]) / distance
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        forward, left = c * ux + s * uy, -s * ux + c * uy
        size = min(p.max_command, p.gain * abs(error_m))
        sign = 1.0 if error_m > 0 else -1.0
        return sign * size * left, sign * size * forward

    def plausible(self, here_m: tuple[float, float], bearing_rad: float) -> bool:
        """Whether a box seen along bearing_rad from here can be the target."""
        target = self.target_m
        if target is None:
            return True
        towards = math.atan2(target[1] - here_m[1], target[0] - here_m[0])
        limit = math.radians(self.params.max_bearing_error_deg)
        return abs(wrap_angle_rad(bearing_rad - towards)) <= limit

    def expected_box(
        self,
        here_m: tuple[float, float],
        yaw_rad: float,
        above_axis_rad: float,
        focal_px: float,
        image_size_px: tuple[int, int],
    ) -> BoxPx | None:
        """Where the target should be in the image now: along its bearing from here,
        above_axis_rad above the camera's axis, as tall as it was while the fence learnt
        (scaled by the distance), square. None: not placed yet, or out of the image."""
        target, radius = self.target_m, self.radius_m
        if target is None or radius is None or self.box_height_px <= 0:
            return None
        distance = math.dist(here_m, target)
        if distance <= 1e-6:
            return None
        width_px, height_px = image_size_px
        left_rad = wrap_angle_rad(
            math.atan2(target[1] - here_m[1], target[0] - here_m[0]) - yaw_rad
        )
        if abs(left_rad) >= math.pi / 2 or abs(above_axis_rad) >= math.pi / 2:
            return None
        size = self.box_height_px * radius / distance
        cx = width_px / 2 - focal_px * math.tan(left_rad)
        cy = height_px / 2 - focal_px * math.tan(above_axis_rad)
        box = BoxPx.from_center(cx, cy, size, size)
        inside = box.x >= 0 and box.y >= 0 and box.x_max <= width_px and box.y_max <= height_px
        return box if inside else None
