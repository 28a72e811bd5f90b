"""The orbit: frame the target for photographs, then circle it at that framing.

Pressing Orbit does not circle at whatever distance the target was selected from (4.5 m
across a 6 m room from the start pad). `OrbitController` first *frames* it: it flies
towards (or away from) the target until the target's box is `framing_frac` of the
image's height (0.35 by default: the soccer ball from about 0.65 m with the
80-degree camera), keeping it centred, and only then *circles* it, holding that box height.
Everything it uses is what a real drone has: the box and its growth, the camera's
field of view and the drone's telemetry (`orbit_range.RangeEstimator` turns those into
metres). No ground truth.

The orbit stays in the room: its radius is at most `max_radius_m` (1.0 m by default).
Once the target's distance is known (from the approach, or from the circling itself)
the framing is tightened where needed so that the radius fits, and an orbit asked for
with a radius over the limit is refused (`check_radius`).

Phases (`OrbitPhase`): FRAMING, CIRCLING, and SEARCHING while the target is lost
(`orbit_search.OrbitSearch` flies that; the controller only remembers where it was).
The progress, `turned_deg`, counts only the circling: it is the heading's turn, which
equals the angle flown round the target while the target stays centred.

Signs as in `autopilot`: ORBIT RIGHT slides right (roll < 0) and turns left (yaw rate
> 0), counter-clockwise seen from above; pitch > 0 flies forward.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from sketchpilot.checks import check_range
from sketchpilot.control.orbit_fence import FenceParams, OrbitFence
from sketchpilot.control.orbit_plan import OrbitPhase as OrbitPhase  # (it used to live here)
from sketchpilot.control.orbit_plan import OrbitStatus as OrbitStatus
from sketchpilot.control.orbit_plan import check_framing
from sketchpilot.control.orbit_range import RangeEstimator
from sketchpilot.control.pd import PdController, PdGains
from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import wrap_angle_rad

# How much the box must grow before the framing trusts its distance: a little more than
# the range fit's default `min_growth`.
PROBE_GROWTH = 1.5
# A heading step faster than this many times the drone's full yaw rate is a jump (a
# gust, a collision, a reset), not the orbit's progress.
JUMP_FACTOR = 1.5
# The circling turns at most this many times its speed (see `_circle`).
MAX_TURN_FACTOR = 1.15


@dataclass(frozen=True, slots=True)
class OrbitParams:
    """How an orbit frames, circles and searches.

    framing_frac: the target's box height as a share of the image height to circle
    at, in [0.05, 0.45] (default 0.35: the soccer ball from about 0.65 m; the page and
    `OrbitPlan.framing_frac` override it).
    max_radius_m: the largest orbit radius, of the drone's centre, in [0.3, 20] (default
    1.0 m: with the AR.Drone's 0.52 m hull the orbit needs 2.7 m of clear floor, and it
    keeps clear of a wall 1.5 m from the object); radius_margin: the circling
    may exceed it by this share before the framing is tightened, in [0, 1].
    framing_tolerance: framed when the box height is within this share of the goal, in
    (0, 1); framing_settle_s: ... and the target centred (error_x under
    centred_error), for this long, >= 0; framing_timeout_s: circle anyway after this
    long (the target could not be framed, for example the guard stopped the approach).
    approach_max_pitch: the fastest the framing flies (command fraction, (0, 1]).
    distance: PD gains on the distance error h_goal / h - 1 (positive: too far).
    search_s: how long a target lost during an orbit is searched for, > 0 (10 s);
    search_backoff_m: how far the search backs off, >= 0 (0.3 m; never beyond
    max_radius_m).
    fence: how the circling keeps to its radius round the target's place whatever the
    box says, and which boxes can be the target (`orbit_fence`).

    Raises:
        ValueError: a value out of its range.
    """

    framing_frac: float = 0.35
    max_radius_m: float = 1.0
    radius_margin: float = 0.1
    framing_tolerance: float = 0.12
    framing_settle_s: float = 1.0
    framing_timeout_s: float = 40.0
    centred_error: float = 0.08
    approach_max_pitch: float = 0.2
    distance: PdGains = field(default_factory=lambda: PdGains(kp=0.6, kd=0.6))
    search_s: float = 10.0
    search_backoff_m: float = 0.3
    fence: FenceParams = field(default_factory=FenceParams)

    def __post_init__(self) -> None:
        check_framing(self.framing_frac)
        check_range("max_radius_m", self.max_radius_m, 0.3, 20.0)
        check_range("radius_margin", self.radius_margin, 0.0, 1.0)
        check_range("framing_tolerance", self.framing_tolerance, 1e-3, 0.99)
        check_range("framing_settle_s", self.framing_settle_s, 0.0, 60.0)
        check_range("framing_timeout_s", self.framing_timeout_s, 1.0, 600.0)
        check_range("centred_error", self.centred_error, 1e-3, 0.5)
        check_range("approach_max_pitch", self.approach_max_pitch, 1e-3, 1.0)
        check_range("search_s", self.search_s, 0.1, 600.0)
        check_range("search_backoff_m", self.search_backoff_m, 0.0, 3.0)


def check_radius(radius_m: float | None, params: OrbitParams) -> None:
    """Refuse an orbit asked for with a radius over the limit.

    Raises:
        CommandRejected: radius_m is larger than params.max_radius_m.
    """
    if radius_m is not None and radius_m > params.max_radius_m:
        raise CommandRejected(
            f"an orbit of {radius_m:g} m radius is larger than the {params.max_radius_m:g} m "
            "limit that keeps it inside the room: ask for a smaller radius (or start "
            "sketchpilot serve with a larger --orbit-max-radius where there is room)"
        )


@dataclass(frozen=True, slots=True)
class OrbitDecision:
    """The orbit's axes for one frame (yaw rate already includes the orbit's turn)."""

    roll: float
    pitch: float
    yaw_rate: float
    turned_deg: float
    framed_now: bool = False
    failed: str | None = None


class OrbitController:
    """Framing, then circling, for one orbit (see the module docstring); pure.

    The autopilot owns it: `decide` is called on every tracked frame of the orbit with
    the autopilot's own yaw-rate PD output and the frame's measurements.
    """

    def __init__(
        self,
        params: OrbitParams,
        *,
        speed_deg_s: float,
        sign: int,
        angle_deg: float | None,
        framing_frac: float | None,
        radius_m: float | None,
        image_height_px: int,
        start_height_px: float,
        ranges: RangeEstimator,
        max_yaw_rate_rad_s: float,
        start_roll: float,
        max_roll: float,
        max_pitch: float,
        roll_gain: float,
        roll_kp: float,
        ramp_s: float,
    ) -> None:
        check_radius(radius_m, params)
        self.params = params
        self.angle_deg = angle_deg
        self.framing_frac = params.framing_frac if framing_frac is None else framing_frac
        self.radius_m = radius_m
        self._speed_rad_s = math.radians(speed_deg_s)
        self._sign = sign
        self._image_height_px = image_height_px
        self._start_height_px = start_height_px
        self._probe = True
        self._ranges = ranges
        self._max_yaw_rate = max_yaw_rate_rad_s
        self._start_roll = start_roll
        self._max_roll = max_roll
        self._max_pitch = max_pitch
        self._roll_gain = roll_gain
        self._roll_kp = roll_kp
        self._ramp_s = ramp_s
        self._distance = PdController(params.distance)
        self.phase = OrbitPhase.FRAMING
        self._framed_for_s = 0.0
        self._framing_s = 0.0
        self._circle_goal_px: float | None = None
        self._strafe = start_roll
        self._elapsed_s = 0.0
        self._turned_rad = 0.0
        self._last_yaw_rad: float | None = None
        self._resume_phase = OrbitPhase.FRAMING
        self.fence = OrbitFence(params.fence, params.max_radius_m)

    @property
    def turned_deg(self) -> float:
        return math.degrees(self._turned_rad)

    @property
    def done(self) -> bool:
        return self.angle_deg is not None and self.turned_deg >= self.angle_deg

    def goal_height_px(self) -> float:
        """The box height the orbit holds: the framing, tightened to fit the radius."""
        goal = self.framing_frac * self._image_height_px
        if self.phase is OrbitPhase.CIRCLING and self._circle_goal_px is not None:
            goal = self._circle_goal_px
        k = self._ranges.scale_m_px
        if k is not None and self.radius_m is not None and self.phase is OrbitPhase.FRAMING:
            goal = k / self.radius_m
        limit_m = self.params.max_radius_m
        if self.phase is OrbitPhase.CIRCLING:
            limit_m *= 1.0 + self.params.radius_margin
        # Each measure of K limits the radius: the larger (the circling's, which counts
        # the drone's centre) keeps the drone further inside the room.
        for scale in (self._ranges.fit_scale_m_px, self._ranges.orbit_scale_m_px):
            if scale is not None:
                goal = max(goal, scale / limit_m)
        if self.phase is OrbitPhase.FRAMING and self._ranges.fit_scale_m_px is None and self._probe:
            # The distance is not known yet (the box has hardly changed since the
            # selection): fly closer until the growth measures it, then frame.
            goal = max(goal, PROBE_GROWTH * self._start_height_px)
        return goal

    def radius_estimate_m(self, box_height_px: float) -> float | None:
        """The orbit's radius now: the circling's own measure, or K / h."""
        if self.phase is OrbitPhase.CIRCLING and self._ranges.orbit_radius_m is not None:
            return self._ranges.orbit_radius_m
        return self._ranges.range_m(box_height_px)

    def status(self, box_height_px: float, search_left_s: float | None = None) -> OrbitStatus:
        return OrbitStatus(
            phase=self.phase,
            turned_deg=self.turned_deg,
            angle_deg=self.angle_deg,
            framing_frac=self.framing_frac,
            radius_m=self.radius_estimate_m(box_height_px),
            max_radius_m=self.params.max_radius_m,
            search_left_s=search_left_s,
        )

    def pause(self) -> None:
        """The target is lost: searching (the turn made meanwhile does not count)."""
        if self.phase is not OrbitPhase.SEARCHING:
            self._resume_phase = self.phase
        self.phase = OrbitPhase.SEARCHING

    def resume(self, passed_rad: float = 0.0) -> None:
        """Go on from where the orbit stopped (after a search, or stop and go), or from
        passed_rad further round (the heading's turn during a search: back to where the
        target was seen, or on past an obstacle), so that the angle says where it is."""
        if self.phase is OrbitPhase.SEARCHING:
            self.phase = self._resume_phase
            if self.phase is OrbitPhase.CIRCLING:
                self._turned_rad += self._sign * passed_rad
        self._last_yaw_rad = None
        self._elapsed_s = 0.0
        self._strafe = self._start_roll
        self._framed_for_s = 0.0
        self._distance.reset()
        self._ranges.restart_orbit()

    def decide(
        self,
        *,
        dt_s: float,
        box_height_px: float,
        error_x: float,
        yaw_rate: float,
        yaw_rad: float | None,
        lateral_m_s: float | None,
        here_m: tuple[float, float] | None = None,
        bearing_rad: float | None = None,
    ) -> OrbitDecision:
        """The orbit's roll, pitch and yaw rate for one tracked frame.

        dt_s: since the last tracked frame (0 for the first). yaw_rate: the autopilot's
        centring PD output. yaw_rad, lateral_m_s: the telemetry's heading and sideways
        speed; here_m: the drone's place by its odometer, bearing_rad: the target's
        bearing (None without telemetry).
        """
        if self.phase is OrbitPhase.SEARCHING:
            self.resume()
        step_s = min(max(dt_s, 0.0), self.params.distance.max_gap_s)
        pd_dt_s = dt_s if dt_s > 0 else 1.0
        goal_px = self.goal_height_px()
        error = self._distance_error(goal_px, box_height_px)
        pitch = self._distance.update(error, pd_dt_s)
        if self.phase is OrbitPhase.FRAMING:
            return self._frame(step_s, pitch, error, error_x, yaw_rate, goal_px)
        decision = self._circle(
            step_s, pitch, error_x, yaw_rate, yaw_rad, lateral_m_s, box_height_px
        )
        if here_m is None or bearing_rad is None or yaw_rad is None:
            return decision
        self.fence.learn(step_s, here_m, bearing_rad, self._ranges.orbit_radius_m, box_height_px)
        push = self.fence.push(here_m, yaw_rad)
        if push is None:
            return decision
        # Outside the band: back towards it, whatever the box says.
        roll = min(max(decision.roll + push[0], -self._max_roll), self._max_roll)
        return dataclasses.replace(decision, roll=roll, pitch=push[1])

    def _distance_error(self, goal_px: float, box_height_px: float) -> float:
        """goal / distance - 1 from the box, or from the distance flown where that says
        the drone is closer: a tracker whose box stops growing must not draw the drone
        onto the target."""
        error = goal_px / box_height_px - 1.0
        k = self._ranges.fit_scale_m_px
        reckoned_m = self._ranges.dead_reckoned_m()
        if k is not None and reckoned_m is not None:
            error = min(error, reckoned_m / (k / goal_px) - 1.0)
        return error

    def _frame(
        self,
        step_s: float,
        pitch: float,
        error: float,
        error_x: float,
        yaw_rate: float,
        goal_px: float,
    ) -> OrbitDecision:
        p = self.params
        self._framing_s += step_s
        framed = abs(error) <= p.framing_tolerance and abs(error_x) <= p.centred_error
        self._framed_for_s = self._framed_for_s + step_s if framed else 0.0
        limit = p.approach_max_pitch
        pitch = min(max(pitch, -limit), limit)
        if self._framing_s >= p.framing_timeout_s and self._ranges.scale_m_px is None:
            # Circling at an unknown radius could meet a wall: refuse.
            return OrbitDecision(
                0.0,
                0.0,
                yaw_rate,
                self.turned_deg,
                failed=(
                    f"the orbit could not measure how far away the target is in "
                    f"{p.framing_timeout_s:g} s of framing (was the approach blocked?)"
                ),
            )
        if self._framed_for_s >= p.framing_settle_s or self._framing_s >= p.framing_timeout_s:
            self.phase = OrbitPhase.CIRCLING
            self._ranges.freeze_fit()
            self._circle_goal_px = goal_px
            self.resume()
            return OrbitDecision(0.0, pitch, yaw_rate, self.turned_deg, framed_now=True)
        return OrbitDecision(0.0, pitch, yaw_rate, self.turned_deg)

    def _circle(
        self,
        step_s: float,
        pitch: float,
        error_x: float,
        yaw_rate: float,
        yaw_rad: float | None,
        lateral_m_s: float | None,
        box_height_px: float,
    ) -> OrbitDecision:
        sign = self._sign
        if yaw_rad is not None:
            if self._last_yaw_rad is not None:
                step = wrap_angle_rad(yaw_rad - self._last_yaw_rad)
                # A jump no orbit flies between two frames (a gust, a collision) is
                # not progress round the target.
                if abs(step) <= JUMP_FACTOR * self._max_yaw_rate * max(step_s, 0.05):
                    self._turned_rad += sign * step
                if lateral_m_s is not None and step_s > 0:
                    self._ranges.observe_orbit(step_s, box_height_px, lateral_m_s, step / step_s)
            self._last_yaw_rad = yaw_rad
        # Feed the orbit's turn forward; if the strafe is too slow for it, the target
        # drifts the way the drone turns away from (error_x of the orbit's sign), so the
        # strafe grows until the target sits centred. The turn ramps up over ramp_s so
        # that the strafe can grow with it.
        self._elapsed_s += step_s
        ramp = min(1.0, self._elapsed_s / self._ramp_s) if self._ramp_s > 0 else 1.0
        full = self._speed_rad_s / self._max_yaw_rate
        # The centring may slow the turn, but not speed it past MAX_TURN_FACTOR: a
        # strafe too fast for the turn then shows as error_x and slows down, and the
        # photos (one a second) skip no side of the target.
        turn = min(sign * (yaw_rate + ramp * sign * full), MAX_TURN_FACTOR * full)
        yaw = min(max(sign * turn, -1.0), 1.0)
        self._strafe += self._roll_gain * sign * error_x * step_s
        self._strafe = min(max(self._strafe, 0.0), self._max_roll)
        strafe = self._strafe + self._roll_kp * sign * error_x
        roll = -sign * min(max(strafe, 0.0), self._max_roll)
        pitch = min(max(pitch, -self._max_pitch), self._max_pitch)
        return OrbitDecision(roll, pitch, yaw, self.turned_deg)
