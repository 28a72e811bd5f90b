"""The autopilot: tracking result + telemetry -> a command for the axes it owns.

Pure and clocked from outside: `Autopilot.update` is called once per tracked frame with
the frame's capture time, and returns an `AutopilotOutput`; it never reads a clock and
never talks to the drone.

Signs, defined here once (image frame x right, y down; `Command` is REP-103):

- error_x = (x_centroid - x_center) / width, in [-0.5, 0.5]; positive when the target
  is right of the image centre. The drone must turn right (clockwise seen from above),
  which is a negative yaw rate: yaw_rate = -PD(error_x).
- error_y = (y_centroid - y_center) / height; positive when the target is below the
  centre. The drone must descend: vz = -PD(error_y).
- distance error = h_ref / h - 1 (h: the box height now, h_ref: at the orbit's start);
  positive when the target looks smaller than it should (too far): pitch = +PD(error),
  forward.
- ORBIT to the RIGHT: the drone slides to its right (roll < 0) and turns left to keep
  the target centred (yaw rate > 0): seen from above it circles the target
  counter-clockwise. LEFT is the mirror image.

TRACKING (the paper's semi-autonomous mode) owns yaw and altitude only; the pilot
keeps the translation pad. The distance guard (the paper's crash prevention from the
target's scale) takes the pitch axis while the target looks too close: it backs off.
ORBIT owns every axis: roll strafes around the target, yaw keeps it centred, pitch holds
the distance from the box's scale, vz the altitude.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from sketchpilot.command import PartialCommand
from sketchpilot.control.pd import PdController, PdGains
from sketchpilot.drone.api import Telemetry
from sketchpilot.geometry import BoxPx, wrap_angle_rad
from sketchpilot.vision.tracker import TrackResult

TOO_CLOSE_WARNING = "too close to the target: forward motion is blocked, backing off"


def _clamp(value: float, limit: float) -> float:
    return -limit if value < -limit else limit if value > limit else value


def _check_range(name: str, value: float, low: float, high: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {value:g}")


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
    """An orbit around the tracked target at the current distance.

    speed_deg_s: angular speed around the target, in (0, 45].
    direction: see `OrbitDirection`.
    angle_deg: how far to go around, in (0, 3600]; None circles until stopped.

    Raises:
        ValueError: a value is out of its range.
    """

    speed_deg_s: float = 10.0
    direction: OrbitDirection = OrbitDirection.RIGHT
    angle_deg: float | None = 360.0

    def __post_init__(self) -> None:
        _check_range("orbit speed_deg_s", self.speed_deg_s, 1e-6, 45.0)
        if not isinstance(self.direction, OrbitDirection):
            raise ValueError(f"orbit direction must be left or right, got {self.direction!r}")
        if self.angle_deg is not None:
            _check_range("orbit angle_deg", self.angle_deg, 1e-6, 3600.0)


@dataclass(frozen=True, slots=True)
class AutopilotParams:
    """Tuning of the autopilot; the PD defaults are the paper's (K_p = K_d = 0.25).

    yaw, vz: PD gains on error_x and error_y. distance: PD gains on the distance error
    (ORBIT). too_close_height_frac: the guard trips when the box is taller than this
    fraction of the image, in (0, 1]. too_close_growth: ... or taller than this many
    times its height at selection, >= 1. guard_release: the guard releases once both
    ratios fall below this fraction of their limits, in (0, 1]. backoff_pitch: the pitch
    fraction used to back off, in [0, 1]. max_yaw_rate_rad_s: the drone's full-scale yaw
    rate, used to feed the orbit's turn forward (the AR.Drone's default is 100 deg/s).
    orbit_max_roll, orbit_max_pitch: limits of the orbit's strafe and distance hold, in
    [0, 1]. orbit_roll_gain: how fast the strafe adapts to keep the target centred, per
    unit error_x per second, >= 0, and orbit_roll_kp its proportional part, >= 0.
    orbit_start_roll: the strafe the orbit starts with. orbit_ramp_s: the orbit's turn
    ramps up to its speed over this time, in [0, 60].
    min_altitude_m, max_altitude_m: the autopilot never descends below / climbs above.

    Raises:
        ValueError: a value is out of its range.
    """

    yaw: PdGains = field(default_factory=PdGains)
    vz: PdGains = field(default_factory=PdGains)
    distance: PdGains = field(default_factory=lambda: PdGains(kp=0.6, kd=0.6))
    too_close_height_frac: float = 0.55
    too_close_growth: float = 2.0
    guard_release: float = 0.9
    backoff_pitch: float = 0.12
    max_yaw_rate_rad_s: float = math.radians(100.0)
    orbit_max_roll: float = 0.4
    orbit_max_pitch: float = 0.2
    orbit_roll_gain: float = 2.0
    orbit_roll_kp: float = 1.0
    orbit_start_roll: float = 0.05
    orbit_ramp_s: float = 3.0
    min_altitude_m: float = 0.3
    max_altitude_m: float = 3.0

    def __post_init__(self) -> None:
        _check_range("too_close_height_frac", self.too_close_height_frac, 1e-6, 1.0)
        _check_range("too_close_growth", self.too_close_growth, 1.0, 1e6)
        _check_range("guard_release", self.guard_release, 1e-6, 1.0)
        _check_range("backoff_pitch", self.backoff_pitch, 0.0, 1.0)
        _check_range("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, 1e-6, 100.0)
        _check_range("orbit_max_roll", self.orbit_max_roll, 0.0, 1.0)
        _check_range("orbit_max_pitch", self.orbit_max_pitch, 0.0, 1.0)
        _check_range("orbit_roll_gain", self.orbit_roll_gain, 0.0, 1e6)
        _check_range("orbit_roll_kp", self.orbit_roll_kp, 0.0, 1e6)
        _check_range("orbit_start_roll", self.orbit_start_roll, 0.0, self.orbit_max_roll)
        _check_range("orbit_ramp_s", self.orbit_ramp_s, 0.0, 60.0)
        _check_range("min_altitude_m", self.min_altitude_m, 0.0, 1e3)
        _check_range("max_altitude_m", self.max_altitude_m, self.min_altitude_m, 1e3)


@dataclass(frozen=True, slots=True)
class AutopilotOutput:
    """One decision of the autopilot.

    command: the axes it owns now (None: left to the pilot or to hover).
    error_x, error_y: the normalised centroid errors (see the module docstring).
    too_close: the distance guard holds the pitch axis (backing off). warning: text for
    the pilot, or None. orbit_turned_deg: how far the current orbit has gone around (0
    outside ORBIT). orbit_done: the orbit reached its angle.
    """

    command: PartialCommand
    error_x: float = 0.0
    error_y: float = 0.0
    too_close: bool = False
    warning: str | None = None
    orbit_turned_deg: float = 0.0
    orbit_done: bool = False


def centroid_errors(box_px: BoxPx, width_px: int, height_px: int) -> tuple[float, float]:
    """The paper's (error_x, error_y) of a box in a width x height image.

    Raises:
        ValueError: the image size is not positive.
    """
    if width_px <= 0 or height_px <= 0:
        raise ValueError(f"image size must be positive, got {width_px}x{height_px}")
    return (box_px.cx - width_px / 2) / width_px, (box_px.cy - height_px / 2) / height_px


class Autopilot:
    """Follow, distance guard and orbit for one selected target (see the module docstring).

    Call `select` when the tracker is initialised on a target, `update` on every tracked
    frame, and `start_orbit` / `stop_orbit` to circle the target.
    """

    def __init__(self, params: AutopilotParams | None = None) -> None:
        self._params = params if params is not None else AutopilotParams()
        p = self._params
        self._yaw = PdController(p.yaw)
        self._vz = PdController(p.vz)
        self._distance = PdController(p.distance)
        self._selected_height_px: float | None = None
        self._last_time_s: float | None = None
        self._too_close = False
        self._orbit: OrbitPlan | None = None
        self._orbit_ref_height_px = 0.0
        self._orbit_strafe = 0.0
        self._orbit_turned_rad = 0.0
        self._orbit_elapsed_s = 0.0
        self._last_yaw_rad: float | None = None
        self._last_output: AutopilotOutput | None = None

    @property
    def params(self) -> AutopilotParams:
        return self._params

    @property
    def orbit(self) -> OrbitPlan | None:
        return self._orbit

    def select(self, box_px: BoxPx) -> None:
        """A new target, selected with this box: forget everything about the last."""
        self._yaw.reset()
        self._vz.reset()
        self._selected_height_px = box_px.h
        self._last_time_s = None
        self._last_output = None
        self._too_close = False
        self.stop_orbit()

    def start_orbit(self, plan: OrbitPlan, box_px: BoxPx) -> None:
        """Circle the target, holding the distance at which it looks like `box_px`.

        Raises:
            ValueError: no target is selected.
        """
        if self._selected_height_px is None:
            raise ValueError("select a target before starting an orbit")
        self._orbit = plan
        self._orbit_ref_height_px = box_px.h
        self._orbit_strafe = self._params.orbit_start_roll
        self._orbit_turned_rad = 0.0
        self._orbit_elapsed_s = 0.0
        self._last_yaw_rad = None
        self._last_output = None
        self._distance.reset()

    def stop_orbit(self) -> None:
        self._orbit = None
        self._last_output = None
        self._orbit_turned_rad = 0.0
        self._last_yaw_rad = None

    def update(
        self,
        result: TrackResult,
        telemetry: Telemetry | None,
        width_px: int,
        height_px: int,
        time_s: float,
    ) -> AutopilotOutput:
        """The command for one tracked frame captured at `time_s`.

        A result that is not ok gives hover on every axis and leaves the controllers'
        memory alone. telemetry may be None (no sample yet): the altitude limits and the
        orbit's turn count then wait for one.

        Raises:
            ValueError: no target is selected, the image size is not positive, or
                time_s is not finite.
        """
        if self._selected_height_px is None:
            raise ValueError("select a target before updating the autopilot")
        if not math.isfinite(time_s):
            raise ValueError(f"time_s must be finite, got {time_s!r}")
        error_x, error_y = centroid_errors(result.box_px, width_px, height_px)
        if not result.ok:
            return AutopilotOutput(PartialCommand(0.0, 0.0, 0.0, 0.0), error_x, error_y)
        last_s = self._last_time_s
        if self._last_output is not None and last_s is not None and time_s <= last_s:
            # The same frame again (or one older than the last): nothing new to act on.
            return self._last_output
        output = self._decide(result, telemetry, error_x, error_y, height_px, time_s)
        self._last_output = output
        return output

    def _decide(
        self,
        result: TrackResult,
        telemetry: Telemetry | None,
        error_x: float,
        error_y: float,
        height_px: int,
        time_s: float,
    ) -> AutopilotOutput:
        p = self._params
        dt_s = self._dt_s(time_s)
        # The PD controllers ignore dt on their first update, so any positive value will do.
        pd_dt_s = dt_s if dt_s > 0 else 1.0
        yaw_rate = -self._yaw.update(error_x, pd_dt_s)
        vz = -self._vz.update(error_y, pd_dt_s)
        if telemetry is not None and (
            (vz < 0 and telemetry.altitude_m <= p.min_altitude_m)
            or (vz > 0 and telemetry.altitude_m >= p.max_altitude_m)
        ):
            vz = 0.0
        too_close = self._guard(result.box_px.h, height_px)
        warning = TOO_CLOSE_WARNING if too_close else None
        backoff = -p.backoff_pitch
        if self._orbit is None:
            pitch = backoff if too_close else None
            return AutopilotOutput(
                PartialCommand(None, pitch, vz, yaw_rate), error_x, error_y, too_close, warning
            )

        plan = self._orbit
        sign = plan.direction.sign
        turned_rad = self._count_turn(telemetry, sign)
        # Feed the orbit's turn forward; if the strafe is too slow for it, the target
        # drifts the way the drone turns away from (error_x of the orbit's sign), so the
        # strafe grows until the target sits centred.
        # The turn ramps up over orbit_ramp_s so that the strafe can grow with it.
        self._orbit_elapsed_s += dt_s
        ramp = min(1.0, self._orbit_elapsed_s / p.orbit_ramp_s) if p.orbit_ramp_s > 0 else 1.0
        feed = ramp * sign * math.radians(plan.speed_deg_s) / p.max_yaw_rate_rad_s
        yaw_rate = _clamp(yaw_rate + feed, 1.0)
        step_s = min(dt_s, p.yaw.max_gap_s)  # a long gap in tracking is not a long error
        self._orbit_strafe += p.orbit_roll_gain * sign * error_x * step_s
        self._orbit_strafe = min(max(self._orbit_strafe, 0.0), p.orbit_max_roll)
        strafe = self._orbit_strafe + p.orbit_roll_kp * sign * error_x
        roll = -sign * min(max(strafe, 0.0), p.orbit_max_roll)
        distance_error = self._orbit_ref_height_px / result.box_px.h - 1.0
        pitch = _clamp(self._distance.update(distance_error, pd_dt_s), p.orbit_max_pitch)
        if too_close:
            pitch = backoff
        turned_deg = math.degrees(turned_rad)
        done = plan.angle_deg is not None and turned_deg >= plan.angle_deg
        return AutopilotOutput(
            PartialCommand(roll, pitch, vz, yaw_rate),
            error_x,
            error_y,
            too_close,
            warning,
            orbit_turned_deg=turned_deg,
            orbit_done=done,
        )

    def _dt_s(self, time_s: float) -> float:
        """Seconds since the last tracked frame; 0 for the first after a selection."""
        last, self._last_time_s = self._last_time_s, time_s
        return 0.0 if last is None else time_s - last

    def _guard(self, box_height_px: float, image_height_px: int) -> bool:
        p = self._params
        assert self._selected_height_px is not None
        frac = box_height_px / image_height_px / p.too_close_height_frac
        growth = box_height_px / self._selected_height_px / p.too_close_growth
        worst = max(frac, growth)
        # Hysteresis: trip at the limit, release well below it, so it does not chatter.
        self._too_close = worst >= p.guard_release if self._too_close else worst >= 1.0
        return self._too_close

    def _count_turn(self, telemetry: Telemetry | None, sign: int) -> float:
        """The orbit's progress: the heading's turn in the orbit's direction, radians.

        With the target centred, the heading turns exactly as the drone goes round it.
        """
        if telemetry is not None:
            if self._last_yaw_rad is not None:
                step = wrap_angle_rad(telemetry.yaw_rad - self._last_yaw_rad)
                self._orbit_turned_rad += sign * step
            self._last_yaw_rad = telemetry.yaw_rad
        return self._orbit_turned_rad
