"""The autopilot: tracking result + telemetry -> a command for the axes it owns.

Pure and clocked from outside: `Autopilot.update` is called once per tracked frame with
the frame's capture time, and returns an `AutopilotOutput`; it never reads a clock and
never talks to the drone.

Signs, defined here once (image frame x right, y down; `Command` is REP-103):

- error_x = (x_centroid - x_center) / width, in [-0.5, 0.5]; positive when the target
  is right of the image centre. The drone must turn right (clockwise seen from above),
  which is a negative yaw rate: yaw_rate = -PD(error_x).
- error_y = (y_centroid - y_center) / height; positive when the target is below the
  centre. The drone must descend: vz = -PD(error_y), with error_y first corrected for
  the drone's pitch (the camera is fixed to the body), so that it is the target's
  angle below the horizon that counts.
- Beyond the paper, TRACKING adds to the yaw rate the measured rate of the target's
  bearing (heading + its angle in the image), so that a strafing pilot does not leave
  the target lagging off-centre.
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

import math
from dataclasses import dataclass, field

from sketchpilot.checks import check_range
from sketchpilot.command import PartialCommand
from sketchpilot.control.orbit import OrbitController, OrbitParams, OrbitPhase, OrbitStatus
from sketchpilot.control.orbit_fence import OrbitFence

# The plan lives with the orbit; it is imported from here too (the page's messages,
# the command line).
from sketchpilot.control.orbit_plan import DEFAULT_ORBIT_SPEED_DEG_S as DEFAULT_ORBIT_SPEED_DEG_S
from sketchpilot.control.orbit_plan import OrbitDirection as OrbitDirection
from sketchpilot.control.orbit_plan import OrbitPlan as OrbitPlan
from sketchpilot.control.orbit_range import RangeEstimator, toward_speed_m_s
from sketchpilot.control.orbit_search import LastSeen, Odometer, Sightings
from sketchpilot.control.pd import PdController, PdGains, RateFilter
from sketchpilot.drone.api import Telemetry
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.tracker import TrackResult

TOO_CLOSE_WARNING = "too close to the target: forward motion is blocked, backing off"


def _clamp(value: float, limit: float) -> float:
    return -limit if value < -limit else limit if value > limit else value


@dataclass(frozen=True, slots=True)
class AutopilotParams:
    """Tuning of the autopilot.

    yaw, vz: PD gains on error_x and error_y. The paper's K_p = K_d = 0.25 (`paper()`)
    are slow on an AR.Drone-like response (in the simulator: 7.9 s to bring the ball from
    30 % of the image width off-centre to within 5 %; height slower still), so the
    defaults are tuned for it: yaw K_p 1.0, K_d 0.3, vz K_p 2.5, K_d 0.5 (2.1 s, no
    overshoot).
    orbit: how an orbit frames, circles and searches (`OrbitParams`).
    too_close_height_frac: the guard trips when the box is taller than this fraction of
    the image, in (0, 1]; too_close_growth: ... or taller than this many times its
    height at selection (or at the start of an orbit), >= 1; guard_release: it releases
    once both ratios fall below this fraction of their limits, in (0, 1];
    guard_lookahead_s: it trips on the box's height this far ahead at its present growth
    rate (the time-to-contact idea), in [0, 10].
    backoff_pitch: the pitch fraction used to back off, in [0, 1]; brake_per_m_s: more of
    it per m/s that the drone still moves forward (telemetry vx), so that a fast approach
    stops short, >= 0.
    max_yaw_rate_rad_s: the drone's full-scale yaw rate, used to feed turns forward (the
    AR.Drone's default is 100 deg/s).
    yaw_feedforward: in TRACKING, the share (0-2; 0 is the paper's plain PD) of the
    target's measured bearing rate fed forward to the yaw rate, so that the target stays
    centred while the pilot strafes (a PD alone lags by rate / K_p);
    bearing_rate_cutoff_hz: the low-pass corner on that rate; camera_hfov_deg: the
    camera's horizontal field of view, to turn image offsets into angles.
    orbit_max_roll, orbit_max_pitch: limits of the orbit's strafe and distance hold, in
    [0, 1]; orbit_roll_gain: how fast the strafe adapts to keep the target centred, per
    unit error_x per second, >= 0, and orbit_roll_kp its proportional part, >= 0;
    orbit_start_roll: the strafe the orbit starts with; orbit_ramp_s: the orbit's turn
    ramps up to its speed over this time, in [0, 60].
    min_altitude_m, max_altitude_m: the autopilot never descends below / climbs above.

    Raises:
        ValueError: a value is out of its range.
    """

    yaw: PdGains = field(default_factory=lambda: PdGains(kp=1.0, kd=0.3))
    vz: PdGains = field(default_factory=lambda: PdGains(kp=2.5, kd=0.5))
    orbit: OrbitParams = field(default_factory=OrbitParams)
    too_close_height_frac: float = 0.55
    too_close_growth: float = 4.0
    guard_release: float = 0.9
    backoff_pitch: float = 0.12
    brake_per_m_s: float = 0.5
    guard_lookahead_s: float = 0.6
    max_yaw_rate_rad_s: float = math.radians(100.0)
    yaw_feedforward: float = 1.0
    bearing_rate_cutoff_hz: float = 1.0
    camera_hfov_deg: float = 80.0
    orbit_max_roll: float = 0.4
    orbit_max_pitch: float = 0.2
    orbit_roll_gain: float = 2.0
    orbit_roll_kp: float = 1.0
    orbit_start_roll: float = 0.05
    orbit_ramp_s: float = 3.0
    min_altitude_m: float = 0.3
    max_altitude_m: float = 3.0

    @classmethod
    def paper(cls) -> AutopilotParams:
        """The paper's PD on both axes (K_p = K_d = 0.25) and no feed-forward."""
        return cls(yaw=PdGains(), vz=PdGains(), yaw_feedforward=0.0)

    def __post_init__(self) -> None:
        check_range("too_close_height_frac", self.too_close_height_frac, 1e-6, 1.0)
        check_range("too_close_growth", self.too_close_growth, 1.0, 1e6)
        check_range("guard_release", self.guard_release, 1e-6, 1.0)
        check_range("backoff_pitch", self.backoff_pitch, 0.0, 1.0)
        check_range("brake_per_m_s", self.brake_per_m_s, 0.0, 100.0)
        check_range("guard_lookahead_s", self.guard_lookahead_s, 0.0, 10.0)
        check_range("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, 1e-6, 100.0)
        check_range("yaw_feedforward", self.yaw_feedforward, 0.0, 2.0)
        check_range("bearing_rate_cutoff_hz", self.bearing_rate_cutoff_hz, 1e-3, 100.0)
        check_range("camera_hfov_deg", self.camera_hfov_deg, 1.0, 179.0)
        check_range("orbit_max_roll", self.orbit_max_roll, 0.0, 1.0)
        check_range("orbit_max_pitch", self.orbit_max_pitch, 0.0, 1.0)
        check_range("orbit_roll_gain", self.orbit_roll_gain, 0.0, 1e6)
        check_range("orbit_roll_kp", self.orbit_roll_kp, 0.0, 1e6)
        check_range("orbit_start_roll", self.orbit_start_roll, 0.0, self.orbit_max_roll)
        check_range("orbit_ramp_s", self.orbit_ramp_s, 0.0, 60.0)
        check_range("min_altitude_m", self.min_altitude_m, 0.0, 1e3)
        check_range("max_altitude_m", self.max_altitude_m, self.min_altitude_m, 1e3)


@dataclass(frozen=True, slots=True)
class AutopilotOutput:
    """One decision of the autopilot.

    command: the axes it owns now (None: left to the pilot or to hover).
    error_x, error_y: the normalised centroid errors (see the module docstring).
    too_close: the distance guard holds the pitch axis (backing off). warning: text for
    the pilot, or None. orbit_turned_deg: how far the current orbit has gone around (0
    outside ORBIT). orbit_done: the orbit reached its angle. orbit_framed: the orbit
    framed the target on this frame and starts circling. orbit_failed: why the orbit
    cannot go on (None while it can).
    """

    command: PartialCommand
    error_x: float = 0.0
    error_y: float = 0.0
    too_close: bool = False
    warning: str | None = None
    orbit_turned_deg: float = 0.0
    orbit_done: bool = False
    orbit_framed: bool = False
    orbit_failed: str | None = None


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
        self._selected_height_px: float | None = None
        self._last_time_s: float | None = None
        self._too_close = False
        self._orbit: OrbitPlan | None = None
        self._orbit_ctl: OrbitController | None = None
        self._ranges = RangeEstimator()
        self._seen = Sightings()
        self._last_height_px = 0.0
        self._last_output: AutopilotOutput | None = None
        self._bearing = RateFilter(wrap=True)
        self._growth = RateFilter(wrap=False)

    @property
    def params(self) -> AutopilotParams:
        return self._params

    @property
    def orbit(self) -> OrbitPlan | None:
        return self._orbit

    @property
    def orbit_phase(self) -> OrbitPhase | None:
        return None if self._orbit_ctl is None else self._orbit_ctl.phase

    @property
    def last_seen(self) -> LastSeen | None:
        """Where the target was when last seen for sure (for a search after a loss)."""
        return self._seen.last

    @property
    def fence(self) -> OrbitFence | None:
        """The orbit's fence round the target (None outside an orbit)."""
        return None if self._orbit_ctl is None else self._orbit_ctl.fence

    @property
    def odometer(self) -> Odometer:
        """Where the drone is, from its telemetry (a search goes on integrating it)."""
        return self._seen.odometer

    @property
    def ranges(self) -> RangeEstimator:
        """The target's distance, as measured from the box's growth and the telemetry."""
        return self._ranges

    def orbit_status(self, search_left_s: float | None = None) -> OrbitStatus | None:
        """The orbit's progress (None outside an orbit)."""
        if self._orbit_ctl is None:
            return None
        return self._orbit_ctl.status(self._last_height_px, search_left_s)

    def plausible(self, box_px: BoxPx, telemetry: Telemetry | None, width_px: int) -> bool:
        """Whether a tracked box can be the target: False only for a box seen away from
        where an orbit's fence placed the target (`orbit_fence`)."""
        fence = self.fence
        if fence is None or telemetry is None or width_px <= 0:
            return True
        focal_px = width_px / 2 / math.tan(math.radians(self._params.camera_hfov_deg) / 2)
        bearing_rad = telemetry.yaw_rad - math.atan((box_px.cx - width_px / 2) / focal_px)
        return fence.plausible(self.odometer.position_m, bearing_rad)

    def select(self, box_px: BoxPx) -> None:
        """A new target, selected with this box: forget everything about the last."""
        self._yaw.reset()
        self._vz.reset()
        self._selected_height_px = box_px.h
        self._last_time_s = None
        self._last_output = None
        self._too_close = False
        self._bearing = RateFilter(wrap=True)
        self._growth = RateFilter(wrap=False)
        self._ranges.reset()
        self._seen.clear()
        self._last_height_px = box_px.h
        self.stop_orbit()

    def start_orbit(self, plan: OrbitPlan, box_px: BoxPx, image_height_px: int) -> None:
        """Frame the target (unless `plan.frame` is False), then circle it.

        box_px: the target's box now, in an image image_height_px tall.

        Raises:
            ValueError: no target is selected, or a bad image height.
            CommandRejected: plan.radius_m is over the orbit's radius limit.
        """
        if self._selected_height_px is None:
            raise ValueError("select a target before starting an orbit")
        if image_height_px <= 0:
            raise ValueError(f"image height must be positive, got {image_height_px}")
        p = self._params
        controller = OrbitController(
            p.orbit,
            speed_deg_s=plan.speed_deg_s,
            sign=plan.direction.sign,
            angle_deg=plan.angle_deg,
            framing_frac=plan.framing_frac if plan.frame else box_px.h / image_height_px,
            radius_m=plan.radius_m,
            image_height_px=image_height_px,
            start_height_px=box_px.h,
            ranges=self._ranges,
            max_yaw_rate_rad_s=p.max_yaw_rate_rad_s,
            start_roll=p.orbit_start_roll,
            max_roll=p.orbit_max_roll,
            max_pitch=p.orbit_max_pitch,
            roll_gain=p.orbit_roll_gain,
            roll_kp=p.orbit_roll_kp,
            ramp_s=p.orbit_ramp_s,
        )
        if not plan.frame:
            controller.phase = OrbitPhase.CIRCLING
            controller.resume()
        self._orbit, self._orbit_ctl = plan, controller
        # The guard's growth rule is measured from the height the orbit will hold (the
        # framing's, or the present one): a deliberate approach to the framing is not
        # "too close", while growing far past it still is.
        self._selected_height_px = max(box_px.h, controller.goal_height_px())
        self._too_close = False
        self._last_output = None

    def pause_orbit(self) -> None:
        """The target is lost: the orbit waits (searching) where it stopped."""
        if self._orbit_ctl is not None:
            self._orbit_ctl.pause()
            self._last_output = None

    def resume_orbit(self, passed_rad: float = 0.0) -> None:
        """Go on with the orbit from where it stopped (after a search, or a stop), or
        from passed_rad further round (what a search flew round the target)."""
        if self._orbit_ctl is not None:
            self._orbit_ctl.resume(passed_rad)
            self._last_output = None
            self._last_time_s = None
            # What the search flew, no tracked frame saw: the range's dead reckoning
            # must count it (a return towards the target, a back-off).
            self._ranges.add_travel(self._seen.toward_since_newest_m())

    def stop_orbit(self) -> None:
        self._orbit = None
        self._orbit_ctl = None
        self._last_output = None

    def update(
        self,
        result: TrackResult,
        telemetry: Telemetry | None,
        width_px: int,
        height_px: int,
        time_s: float,
    ) -> AutopilotOutput:
        """The command for one tracked frame captured at `time_s`.

        A result that is neither ok nor held gives hover on every axis and leaves the
        controllers' memory alone. telemetry may be None (no sample yet): the altitude
        limits and the orbit's turn count then wait for one.

        Raises:
            ValueError: no target is selected, the image size is not positive, or
                time_s is not finite.
        """
        if self._selected_height_px is None:
            raise ValueError("select a target before updating the autopilot")
        if not math.isfinite(time_s):
            raise ValueError(f"time_s must be finite, got {time_s!r}")
        error_x, error_y = centroid_errors(result.box_px, width_px, height_px)
        if not result.on_target:
            return AutopilotOutput(PartialCommand(0.0, 0.0, 0.0, 0.0), error_x, error_y)
        last_s = self._last_time_s
        if self._last_output is not None and last_s is not None and time_s <= last_s:
            # The same frame again (or one older than the last): nothing new to act on.
            return self._last_output
        output = self._decide(result, telemetry, error_x, error_y, width_px, height_px, time_s)
        self._last_output = output
        return output

    def _decide(
        self,
        result: TrackResult,
        telemetry: Telemetry | None,
        error_x: float,
        error_y: float,
        width_px: int,
        height_px: int,
        time_s: float,
    ) -> AutopilotOutput:
        p = self._params
        dt_s = self._dt_s(time_s)
        # The PD controllers ignore dt on their first update, so any positive value will do.
        pd_dt_s = dt_s if dt_s > 0 else 1.0
        focal_px = width_px / 2 / math.tan(math.radians(p.camera_hfov_deg) / 2)
        yaw_rate = -self._yaw.update(error_x, pd_dt_s)
        bearing_rad = None
        if telemetry is not None:
            # The target's world bearing: the heading less its angle right of the axis.
            bearing_rad = telemetry.yaw_rad - math.atan(error_x * width_px / focal_px)
            rate_rad_s = self._bearing.update(
                bearing_rad, dt_s, p.yaw.max_gap_s, p.bearing_rate_cutoff_hz
            )
            if self._orbit is None:
                feed = p.yaw_feedforward * rate_rad_s / p.max_yaw_rate_rad_s
                yaw_rate = _clamp(yaw_rate + feed, 1.0)
        level_error_y = error_y
        if telemetry is not None:
            # The camera is fixed to the body: pitching (to fly forward or to brake)
            # moves the target up or down the image. Climb on its angle from the horizon.
            below_axis_rad = math.atan(error_y * height_px / focal_px)
            angle_rad = below_axis_rad + telemetry.pitch_rad
            level_error_y = math.tan(_clamp(angle_rad, 1.2)) * focal_px / height_px
            self._observe(
                result.box_px,
                telemetry,
                time_s,
                error_x * width_px / focal_px,
                below_axis_rad,
                angle_rad,
            )
        self._last_height_px = result.box_px.h
        vz = -self._vz.update(level_error_y, pd_dt_s)
        if telemetry is not None and (
            (vz < 0 and telemetry.altitude_m <= p.min_altitude_m)
            or (vz > 0 and telemetry.altitude_m >= p.max_altitude_m)
        ):
            vz = 0.0
        growth_px_s = self._growth.update(result.box_px.h, dt_s, p.yaw.max_gap_s, 2.0)
        too_close = self._guard(result.box_px.h, max(0.0, growth_px_s), height_px)
        warning = TOO_CLOSE_WARNING if too_close else None
        closing_m_s = max(0.0, telemetry.vx_m_s) if telemetry is not None else 0.0
        backoff = -min(1.0, p.backoff_pitch + p.brake_per_m_s * closing_m_s)
        if self._orbit is None:
            pitch = backoff if too_close else None
            return AutopilotOutput(
                PartialCommand(None, pitch, vz, yaw_rate), error_x, error_y, too_close, warning
            )

        controller = self._orbit_ctl
        assert controller is not None
        orbit = controller.decide(
            dt_s=dt_s,
            box_height_px=result.box_px.h,
            error_x=error_x,
            yaw_rate=yaw_rate,
            yaw_rad=None if telemetry is None else telemetry.yaw_rad,
            lateral_m_s=None if telemetry is None else telemetry.vy_m_s,
            here_m=None if telemetry is None else self.odometer.position_m,
            bearing_rad=bearing_rad,
        )
        # The guard's growth reference follows the orbit's goal (tightened to fit the
        # radius limit once the distance is known).
        self._selected_height_px = max(self._selected_height_px or 0.0, controller.goal_height_px())
        pitch = backoff if too_close else orbit.pitch
        return AutopilotOutput(
            PartialCommand(orbit.roll, pitch, vz, orbit.yaw_rate),
            error_x,
            error_y,
            too_close,
            warning,
            orbit_turned_deg=orbit.turned_deg,
            orbit_done=controller.done,
            orbit_framed=orbit.framed_now,
            orbit_failed=orbit.failed,
        )

    def _observe(
        self,
        box_px: BoxPx,
        telemetry: Telemetry,
        time_s: float,
        right_tan: float,
        below_axis_rad: float,
        below_horizon_rad: float,
    ) -> None:
        """Feed the range estimate and remember where the target is (for a search)."""
        azimuth_rad = -math.atan(right_tan)
        toward = toward_speed_m_s(telemetry, azimuth_rad, -below_axis_rad)
        self._ranges.observe_motion(time_s, box_px.h, toward)
        range_m = self._ranges.range_m(box_px.h)
        self._seen.add(time_s, telemetry, -below_horizon_rad, range_m, box_px)

    def _dt_s(self, time_s: float) -> float:
        """Seconds since the last tracked frame; 0 for the first after a selection."""
        last, self._last_time_s = self._last_time_s, time_s
        return 0.0 if last is None else time_s - last

    def _guard(self, box_height_px: float, growth_px_s: float, image_height_px: int) -> bool:
        p = self._params
        assert self._selected_height_px is not None

        selected_px = self._selected_height_px

        def worst(height_px: float) -> float:
            frac = height_px / image_height_px / p.too_close_height_frac
            return max(frac, height_px / selected_px / p.too_close_growth)

        # Judge the box where it will be `guard_lookahead_s` from now at its present
        # growth (the time-to-contact idea), so that a fast approach stops short; trip
        # at the limit and release well below it, so that the guard does not chatter.
        ahead = worst(box_height_px + p.guard_lookahead_s * growth_px_s)
        self._too_close = ahead >= (p.guard_release if self._too_close else 1.0)
        return self._too_close
