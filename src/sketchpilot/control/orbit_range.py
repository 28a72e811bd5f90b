"""How far away the target is, from what a real drone has: the box, its growth, the
camera's intrinsics and the drone's own velocity.

A box's height is inversely proportional to the target's distance: h = K / d, with K
(metres times pixels) the target's size times the focal length, unknown at first. Two
ways to learn it, neither needing to know the object:

- Moving towards or away from the target (the framing before an orbit): the distance
  flown along the line of sight, s (the telemetry's velocity, integrated), and the
  distance are related by d = d0 - s, so s = d0 - K * (1 / h): a straight line in 1/h
  whose slope is -K. A least-squares fit over the approach gives K once the box has
  grown or shrunk enough and the drone has moved far enough to make it well posed.
  Once the fit is known, the distance flown also gives the distance without the box
  (`dead_reckoned_m`): a check on a box that stops growing while the drone closes in.
  What the drone flies while no frame is tracked (a search) is added by `add_travel`.
- Circling the target: the drone slides sideways at v and its heading (which follows
  the target) turns at w, so the radius is v / w, and K = radius * h.

`RangeEstimator` keeps both and answers `range_m(h)`, or None while neither has spoken.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.drone.api import Telemetry


@dataclass(frozen=True, slots=True)
class RangeParams:
    """When the estimates are trusted.

    min_growth: the approach fit needs the box's largest height to be this many times
    its smallest, > 1; min_travel_m: ... and the drone to have moved this far along the
    line of sight, > 0. max_gap_s: a longer gap between two samples (tracking lost) does
    not integrate the velocity across it. min_turn_rate_rad_s: the orbit estimate needs
    the heading to turn at least this fast; orbit_cutoff_hz: its low-pass corner.

    Raises:
        ValueError: a value out of its range.
    """

    min_growth: float = 1.3
    min_travel_m: float = 0.1
    max_gap_s: float = 0.5
    min_turn_rate_rad_s: float = math.radians(3.0)
    orbit_cutoff_hz: float = 0.3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_growth) and self.min_growth > 1.0):
            raise ValueError(f"min_growth must be > 1, got {self.min_growth!r}")
        for name in ("min_travel_m", "max_gap_s", "min_turn_rate_rad_s", "orbit_cutoff_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")


def toward_speed_m_s(telemetry: Telemetry, azimuth_rad: float, elevation_rad: float) -> float:
    """The drone's speed towards a target seen azimuth_rad left of its nose and
    elevation_rad above its body axis (m/s; negative when moving away)."""
    horizontal = telemetry.vx_m_s * math.cos(azimuth_rad) + telemetry.vy_m_s * math.sin(azimuth_rad)
    return horizontal * math.cos(elevation_rad) + telemetry.vz_m_s * math.sin(elevation_rad)


class RangeEstimator:
    """K (see the module docstring) from an approach fit or from circling; pure."""

    def __init__(self, params: RangeParams | None = None) -> None:
        self._params = params if params is not None else RangeParams()
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new target)."""
        self._travel_m = 0.0
        self._last_time_s: float | None = None
        # Running sums for the least-squares line s = a + b * u, u = 1 / h.
        self._n = 0
        self._su = self._ss = self._suu = self._sus = 0.0
        self._h_min = math.inf
        self._h_max = 0.0
        self._s_min = math.inf
        self._s_max = -math.inf
        self._fit_k: float | None = None
        self._fit_d0_m = 0.0
        self._fitting = True
        self._orbit_k: float | None = None
        self._orbit_radius_m: float | None = None
        self.restart_orbit()

    @property
    def scale_m_px(self) -> float | None:
        """K in metres times pixels, or None while unknown. The approach fit wins: it
        is measured over metres of travel, the orbit's over a noisy ratio of rates."""
        return self._fit_k if self._fit_k is not None else self._orbit_k

    @property
    def fit_scale_m_px(self) -> float | None:
        """K from the approach fit alone (None before it is well posed)."""
        return self._fit_k

    @property
    def orbit_scale_m_px(self) -> float | None:
        """K from the circling alone: larger than the fit's by the camera's offset from
        the drone's centre (the circling measures the centre's radius)."""
        return self._orbit_k

    @property
    def orbit_radius_m(self) -> float | None:
        """The radius the circling itself measures (lateral speed / turn rate)."""
        return self._orbit_radius_m

    def range_m(self, box_height_px: float) -> float | None:
        """The target's distance when its box is box_height_px tall, or None."""
        k = self.scale_m_px
        if k is None or box_height_px <= 0:
            return None
        return k / box_height_px

    def observe_motion(self, time_s: float, box_height_px: float, toward_m_s: float) -> None:
        """One tracked frame: the box's height and the speed towards the target."""
        if box_height_px <= 0 or not math.isfinite(box_height_px + toward_m_s + time_s):
            return
        last, self._last_time_s = self._last_time_s, time_s
        if last is not None:
            dt_s = time_s - last
            if 0 < dt_s <= self._params.max_gap_s:
                self._travel_m += toward_m_s * dt_s
        if not self._fitting:
            return
        u, s = 1.0 / box_height_px, self._travel_m
        self._n += 1
        self._su += u
        self._ss += s
        self._suu += u * u
        self._sus += u * s
        self._h_min = min(self._h_min, box_height_px)
        self._h_max = max(self._h_max, box_height_px)
        self._s_min = min(self._s_min, s)
        self._s_max = max(self._s_max, s)
        self._fit()

    def observe_orbit(
        self, dt_s: float, box_height_px: float, lateral_m_s: float, turn_rad_s: float
    ) -> None:
        """One frame while circling: the sideways speed and the heading's turn rate.

        Both are low-passed before their ratio is taken: the ratio of two noisy rates
        is biased (a slow frame-to-frame turn makes a huge radius), their filtered ratio
        is not.
        """
        p = self._params
        if dt_s <= 0 or dt_s > p.max_gap_s:
            return
        alpha = 1.0 - math.exp(-dt_s * 2.0 * math.pi * p.orbit_cutoff_hz)
        self._lateral_m_s += alpha * (lateral_m_s - self._lateral_m_s)
        self._turn_rad_s += alpha * (turn_rad_s - self._turn_rad_s)
        self._orbit_s += dt_s
        # Wait a few filter time constants, and for a turn fast enough to divide by.
        if self._orbit_s < 1.5 / p.orbit_cutoff_hz or abs(self._turn_rad_s) < p.min_turn_rate_rad_s:
            return
        self._orbit_radius_m = abs(self._lateral_m_s / self._turn_rad_s)
        self._orbit_k = self._orbit_radius_m * box_height_px

    def freeze_fit(self) -> None:
        """Stop adding frames to the approach fit (the framing is done): from here on
        only the distance flown is counted, so that a box whose size the tracker gets
        wrong later cannot bend the line, and `dead_reckoned_m` can check the box."""
        self._fitting = False

    def dead_reckoned_m(self) -> float | None:
        """The target's distance from the fitted line and the distance flown since (no
        box involved), or None before the fit; it drifts with the velocity's errors."""
        if self._fit_k is None:
            return None
        return self._fit_d0_m - self._travel_m

    def add_travel(self, toward_m: float) -> None:
        """The drone flew toward_m metres towards the target (negative: away) while no
        frame was tracked (during a search after a loss, from its odometer)."""
        if math.isfinite(toward_m):
            self._travel_m += toward_m

    def restart_orbit(self) -> None:
        """The circling starts (again): its filters start from zero."""
        self._lateral_m_s = self._turn_rad_s = self._orbit_s = 0.0

    def _fit(self) -> None:
        p = self._params
        if self._n < 5 or self._h_max < p.min_growth * self._h_min:
            return
        if self._s_max - self._s_min < p.min_travel_m:
            return
        n = self._n
        var_u = self._suu - self._su * self._su / n
        cov_us = self._sus - self._su * self._ss / n
        if var_u <= 0:
            return
        k = -cov_us / var_u
        if k > 0 and math.isfinite(k):
            self._fit_k = k
            # s = d0 - K u at the means: where the line says the target was at s = 0.
            self._fit_d0_m = (self._ss + k * self._su) / n
