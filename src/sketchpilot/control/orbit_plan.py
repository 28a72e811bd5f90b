"""What an orbit is asked for (its direction, speed, angle, framing or radius), and how
it stands.

`OrbitPlan` is what the page's Orbit button (and `sketchpilot collect --orbit`) asks the
flight for; `sketchpilot.control.orbit` flies it; `OrbitStatus` is its progress.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from sketchpilot.checks import check_range

# The guard's default trip (`AutopilotParams.too_close_height_frac`, 0.55) less its
# release band: a framing tighter than this would hold the drone inside the guard.
MAX_FRAMING_FRAC = 0.45
MIN_FRAMING_FRAC = 0.05


# At one photo a second, 8 degrees a second leaves no 10-degree side of the target
# without a photo even when the speed wavers by a fifth (10 would leave gaps).
DEFAULT_ORBIT_SPEED_DEG_S = 8.0


def check_framing(framing_frac: float) -> float:
    """A framing share of the image height, MIN_FRAMING_FRAC to MAX_FRAMING_FRAC.

    Raises:
        ValueError: out of that range.
    """
    check_range("framing_frac", framing_frac, MIN_FRAMING_FRAC, MAX_FRAMING_FRAC)
    return float(framing_frac)


class OrbitPhase(enum.Enum):
    FRAMING = "framing"
    CIRCLING = "circling"
    SEARCHING = "searching"


@dataclass(frozen=True, slots=True)
class OrbitStatus:
    """An orbit's progress, for the page.

    phase: "framing", "circling" or "searching". turned_deg: how far round it has gone;
    angle_deg: how far it goes (None: until stopped). framing_frac: the box height it
    frames the target at (share of the image). radius_m: the orbit's radius as the
    drone measures it (None until known); max_radius_m: the limit. search_left_s: while
    searching, how long the search goes on.
    """

    phase: OrbitPhase
    turned_deg: float
    angle_deg: float | None
    framing_frac: float
    radius_m: float | None
    max_radius_m: float
    search_left_s: float | None = None


class OrbitDirection(enum.Enum):
    """Which way the drone slides in its own camera view while it circles the target."""

    RIGHT = "right"  # counter-clockwise seen from above
    LEFT = "left"  # clockwise seen from above

    @property
    def sign(self) -> int:
        """+1 when the heading turns counter-clockwise (positive yaw)."""
        return 1 if self is OrbitDirection.RIGHT else -1


@dataclass(frozen=True, slots=True)
class OrbitPlan:
    """An orbit around the tracked target (see `sketchpilot.control.orbit`).

    speed_deg_s: angular speed around the target, in (0, 45] (default 8).
    direction: see `OrbitDirection`.
    angle_deg: how far to go around, in (0, 3600]; None circles until stopped.
    frame: first fly to the framing (True), or circle at the present distance (False).
    framing_frac: the target's box height to frame it at, as a share of the image
    height, in [0.05, 0.45]; None: the flight's default (`OrbitParams.framing_frac`).
    radius_m: circle at this distance instead (once the drone has measured it), in
    [0.3, 20]; None: the framing decides. Larger than the flight's limit is refused
    when the orbit starts.

    Raises:
        ValueError: a value is out of its range.
    """

    speed_deg_s: float = DEFAULT_ORBIT_SPEED_DEG_S
    direction: OrbitDirection = OrbitDirection.RIGHT
    angle_deg: float | None = 360.0
    frame: bool = True
    framing_frac: float | None = None
    radius_m: float | None = None

    def __post_init__(self) -> None:
        check_range("orbit speed_deg_s", self.speed_deg_s, 1e-6, 45.0)
        if not isinstance(self.direction, OrbitDirection):
            raise ValueError(f"orbit direction must be left or right, got {self.direction!r}")
        if self.angle_deg is not None:
            check_range("orbit angle_deg", self.angle_deg, 1e-6, 3600.0)
        if self.framing_frac is not None:
            check_framing(self.framing_frac)
        if self.radius_m is not None:
            check_range("orbit radius_m", self.radius_m, 0.3, 20.0)
