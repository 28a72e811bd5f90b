"""Frames of reference and image boxes, named once.

- Body frame: FLU (x forward, y left, z up), REP-103.
- World frame (simulator): ENU-like room frame, x east, y north, z up, metres; yaw is
  counter-clockwise from +x seen from above, in radians.
- Image frame: pixels, origin at the top-left corner, x right, y down. A box is
  (x, y, w, h): its top-left corner and size, floats, in pixels of the image it was
  measured in.
- A pose (`Pose`): a position in the world frame and an attitude (the simulator's
  truth, a camera's pose in a dataset, a position reckoned from telemetry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class BoxPx:
    """An axis-aligned image box in pixels: top-left (x, y), width w, height h.

    Raises:
        ValueError: a field is not finite, or w or h is not positive.
    """

    x: float
    y: float
    w: float
    h: float

    def __post_init__(self) -> None:
        for name in ("x", "y", "w", "h"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"box {name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"box {name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.w <= 0 or self.h <= 0:
            raise ValueError(f"box size must be positive, got w={self.w:g}, h={self.h:g}")

    @classmethod
    def from_corners(cls, x_min: float, y_min: float, x_max: float, y_max: float) -> BoxPx:
        """The box spanning two corners (the paper's x_min, y_min, x_max, y_max)."""
        return cls(x_min, y_min, x_max - x_min, y_max - y_min)

    @classmethod
    def from_center(cls, cx: float, cy: float, w: float, h: float) -> BoxPx:
        return cls(cx - w / 2, cy - h / 2, w, h)

    @property
    def cx(self) -> float:
        return self.x + self.w / 2

    @property
    def cy(self) -> float:
        return self.y + self.h / 2

    @property
    def x_max(self) -> float:
        return self.x + self.w

    @property
    def y_max(self) -> float:
        return self.y + self.h

    @property
    def area(self) -> float:
        return self.w * self.h

    def iou(self, other: BoxPx) -> float:
        """Intersection over union, in [0, 1]."""
        ix = max(0.0, min(self.x_max, other.x_max) - max(self.x, other.x))
        iy = max(0.0, min(self.y_max, other.y_max) - max(self.y, other.y))
        inter = ix * iy
        union = self.area + other.area - inter
        return inter / union if union > 0 else 0.0

    def scaled(self, factor: float) -> BoxPx:
        """The same box in an image resized by `factor`."""
        return BoxPx(self.x * factor, self.y * factor, self.w * factor, self.h * factor)

    def clipped(self, width_px: int, height_px: int) -> BoxPx | None:
        """The part inside a width x height image, or None if nothing is inside."""
        x0, y0 = max(0.0, self.x), max(0.0, self.y)
        x1, y1 = min(float(width_px), self.x_max), min(float(height_px), self.y_max)
        if x1 <= x0 or y1 <= y0:
            return None
        return BoxPx(x0, y0, x1 - x0, y1 - y0)

    def inside(self, width_px: int, height_px: int) -> bool:
        """True when the whole box lies within a width x height image."""
        return self.x >= 0 and self.y >= 0 and self.x_max <= width_px and self.y_max <= height_px

    def as_list(self) -> list[float]:
        return [self.x, self.y, self.w, self.h]


def wrap_angle_rad(angle_rad: float) -> float:
    """The same angle in [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class Pose:
    """The drone's pose in the world frame: position in metres, attitude in radians."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
