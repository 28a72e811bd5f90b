"""The orbit: framing from far away, then circling, the radius limit, the range estimate
and the search after a loss (an obstacle that hides the target for part of the circle
included), on a small kinematic model with velocity telemetry."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from sketchpilot.command import PartialCommand
from sketchpilot.control.autopilot import Autopilot, AutopilotParams, OrbitPlan
from sketchpilot.control.orbit import MAX_TURN_FACTOR, OrbitParams, OrbitPhase, check_framing
from sketchpilot.control.orbit_fence import FenceParams, OrbitFence
from sketchpilot.control.orbit_range import RangeEstimator
from sketchpilot.control.orbit_search import ARRIVE_S, LastSeen, Odometer, OrbitSearch
from sketchpilot.control.orbit_watch import COAST_S, UNFENCED_COAST_S, OrbitWatch
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import BoxPx, wrap_angle_rad
from sketchpilot.vision.tracker import TrackResult

W, H = 640, 360
HFOV_DEG = 80.0
FOCAL_PX = W / 2 / math.tan(math.radians(HFOV_DEG) / 2)


@dataclass
class Room:
    """A drone in the plane around a 0.22 m ball at the origin, with a speed lag."""

    x_m: float = -4.5
    y_m: float = 0.0
    heading_rad: float = 0.0
    vx_m_s: float = 0.0  # world frame
    vy_m_s: float = 0.0
    size_m: float = 0.22
    lag_s: float = 0.3
    max_box_px: float = math.inf  # a tracker whose box stops growing at this height

    @property
    def distance_m(self) -> float:
        return math.hypot(self.x_m, self.y_m)

    def box(self) -> BoxPx:
        relative = wrap_angle_rad(math.atan2(-self.y_m, -self.x_m) - self.heading_rad)
        size_px = min(FOCAL_PX * self.size_m / self.distance_m, self.max_box_px)
        return BoxPx.from_center(W / 2 - FOCAL_PX * math.tan(relative), H / 2, size_px, size_px)

    def telemetry(self, time_s: float) -> Telemetry:
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return Telemetry(
            time_s,
            DroneState.FLYING,
            80.0,
            1.0,
            yaw_rad=wrap_angle_rad(self.heading_rad),
            vx_m_s=c * self.vx_m_s + s * self.vy_m_s,
            vy_m_s=-s * self.vx_m_s + c * self.vy_m_s,
        )

    def fly(self, roll: float, pitch: float, yaw_rate: float, dt_s: float) -> None:
        forward, left = 2.0 * pitch, 2.0 * roll  # a full stick flies 2 m/s
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        alpha = 1.0 - math.exp(-dt_s / self.lag_s)
        self.vx_m_s += alpha * (forward * c - left * s - self.vx_m_s)
        self.vy_m_s += alpha * (forward * s + left * c - self.vy_m_s)
        self.x_m += self.vx_m_s * dt_s
        self.y_m += self.vy_m_s * dt_s
        self.heading_rad += yaw_rate * math.radians(100) * dt_s


def fly_orbit(
    room: Room, plan: OrbitPlan, params: OrbitParams | None = None, seconds: float = 120.0
) -> tuple[Autopilot, list[tuple[float, OrbitPhase, float, bool]]]:
    """Fly the orbit until done; returns the autopilot and (time, phase, distance,
    too_close) for every frame."""
    autopilot = Autopilot(AutopilotParams(orbit=params or OrbitParams()))
    autopilot.select(room.box())
    autopilot.start_orbit(plan, room.box(), H)
    trace = []
    t_s, dt_s = 0.0, 1 / 30
    while t_s < seconds:
        box = room.box()
        result = TrackResult(box, 30.0, True, (box.cx, box.cy))
        out = autopilot.update(result, room.telemetry(t_s), W, H, t_s)
        phase = autopilot.orbit_phase
        assert phase is not None
        trace.append((t_s, phase, room.distance_m, out.too_close))
        if out.orbit_done:
            break
        cmd = out.command
        room.fly(cmd.roll or 0.0, cmd.pitch or 0.0, cmd.yaw_rate or 0.0, dt_s)
        t_s += dt_s
    return autopilot, trace


def test_an_orbit_from_far_away_frames_the_target_first_then_circles_at_the_framing() -> None:
    room = Room()
    autopilot, trace = fly_orbit(room, OrbitPlan(speed_deg_s=15))
    framing = [d for _, phase, d, _ in trace if phase is OrbitPhase.FRAMING]
    circling = [d for _, phase, d, _ in trace if phase is OrbitPhase.CIRCLING]
    assert framing and circling, "it never framed the target"
    assert framing[0] > 4.0 and framing[-1] < 1.0
    # The default framing: the 0.22 m ball at focal * 0.22 / (framing * 360) m.
    want_m = FOCAL_PX * 0.22 / (OrbitParams().framing_frac * H)
    assert max(abs(d - want_m) for d in circling) < 0.15 * want_m
    assert not any(close for *_, close in trace), "the distance guard tripped"
    # The approach measured the distance from the box's growth and the telemetry alone.
    estimate = autopilot.ranges.range_m(room.box().h)
    assert estimate == pytest.approx(room.distance_m, rel=0.1)
    assert autopilot.orbit is not None and autopilot.orbit_status() is not None


def test_a_box_that_stops_growing_does_not_draw_the_drone_onto_the_target() -> None:
    # The tracker's box grows at most 5 times (from 18.6 px at 4.5 m): short of the
    # framing's 126 px. The distance flown since the approach fit holds the distance.
    room = Room(max_box_px=5 * FOCAL_PX * 0.22 / 4.5)
    _, trace = fly_orbit(room, OrbitPlan(speed_deg_s=15))
    circling = [d for _, phase, d, _ in trace if phase is OrbitPhase.CIRCLING]
    want_m = FOCAL_PX * 0.22 / (OrbitParams().framing_frac * H)
    assert circling and min(circling) > 0.85 * want_m and max(circling) < 1.25 * want_m


def test_a_framing_that_would_need_too_wide_an_orbit_stops_at_the_radius_limit() -> None:
    room = Room()
    params = OrbitParams(max_radius_m=1.2)
    # 5 % of the image height would put the ball 3.9 m away: over the limit.
    _, trace = fly_orbit(room, OrbitPlan(speed_deg_s=15, framing_frac=0.05), params)
    circling = [d for _, phase, d, _ in trace if phase is OrbitPhase.CIRCLING]
    assert circling and max(circling) < 1.2 * 1.1


def test_an_orbit_asked_for_at_a_radius_circles_there() -> None:
    room = Room()
    _, trace = fly_orbit(room, OrbitPlan(speed_deg_s=15, radius_m=1.0))
    circling = [d for _, phase, d, _ in trace if phase is OrbitPhase.CIRCLING]
    assert circling and max(abs(d - 1.0) for d in circling) < 0.15


def test_an_orbit_over_the_radius_limit_is_refused_and_bad_framings_too() -> None:
    room = Room()
    autopilot = Autopilot(AutopilotParams(orbit=OrbitParams(max_radius_m=1.5)))
    autopilot.select(room.box())
    with pytest.raises(CommandRejected, match=r"larger than the 1\.5 m limit"):
        autopilot.start_orbit(OrbitPlan(radius_m=2.0), room.box(), H)
    assert autopilot.orbit is None
    for bad in (0.0, 0.6, math.nan):
        with pytest.raises(ValueError, match="framing_frac"):
            check_framing(bad)
        with pytest.raises(ValueError, match="framing_frac"):
            OrbitPlan(framing_frac=bad)


def test_the_range_fit_needs_growth_and_travel_and_then_gets_the_distance() -> None:
    ranges = RangeEstimator()
    k = 0.22 * FOCAL_PX
    # Hovering 3 m away: the box does not grow, nothing is known.
    for i in range(30):
        ranges.observe_motion(i / 30, k / 3.0, 0.0)
    assert ranges.range_m(k / 3.0) is None
    # Flying towards it at 0.5 m/s from 3 m to 1 m.
    distance_m = 3.0
    for i in range(30, 150):
        ranges.observe_motion(i / 30, k / distance_m, 0.5)
        distance_m -= 0.5 / 30
    assert ranges.range_m(k / 1.0) == pytest.approx(1.0, rel=0.05)


def test_after_the_fit_the_distance_flown_alone_gives_the_distance() -> None:
    ranges = RangeEstimator()
    k = 0.22 * FOCAL_PX
    distance_m = 3.0
    for i in range(120):
        ranges.observe_motion(i / 30, k / distance_m, 0.5)
        distance_m -= 0.5 / 30
    ranges.freeze_fit()
    fitted = ranges.fit_scale_m_px
    # A box stuck at 50 px while the drone flies 0.5 m closer: the fit is not bent,
    # and the distance flown says how close it is.
    for i in range(120, 150):
        ranges.observe_motion(i / 30, 50.0, 0.5)
    assert ranges.fit_scale_m_px == fitted
    reckoned = ranges.dead_reckoned_m()
    assert reckoned is not None and reckoned == pytest.approx(1.0 - 0.5, abs=0.05)


def test_the_circling_measures_its_radius_from_the_sideways_speed_and_the_turn() -> None:
    ranges = RangeEstimator()
    for _ in range(300):
        ranges.observe_orbit(1 / 30, 50.0, lateral_m_s=0.2, turn_rad_s=0.25)
    assert ranges.orbit_radius_m == pytest.approx(0.8, rel=0.02)
    assert ranges.range_m(50.0) == pytest.approx(0.8, rel=0.02)


def telemetry(time_s: float, yaw_rad: float, altitude_m: float, vx_m_s: float) -> Telemetry:
    return Telemetry(time_s, DroneState.FLYING, 80.0, altitude_m, yaw_rad=yaw_rad, vx_m_s=vx_m_s)


def test_the_search_turns_back_backs_off_a_little_and_climbs_to_the_last_elevation() -> None:
    last = LastSeen(
        time_s=0.0,
        heading_rad=0.5,
        elevation_rad=math.atan(0.5 / 1.0),  # 0.5 m above the drone, 1 m away
        altitude_m=1.0,
        range_m=1.0,
    )
    search = OrbitSearch(
        last, 0.0, search_s=10.0, backoff_m=0.3, min_altitude_m=0.3, max_altitude_m=3.0
    )
    first = search.command(telemetry(0.0, 0.0, 1.0, 0.0))
    assert first.yaw_rate is not None and first.yaw_rate > 0  # turn back left, to 0.5 rad
    assert first.pitch is not None and first.pitch < 0  # back off
    assert first.vz is not None and first.vz > 0  # climb towards 1.5 m
    assert first.roll == 0.0  # not circling
    # Backing off at 0.2 m/s for 2 s is 0.4 m: enough, it stops.
    t_s = 0.0
    while t_s < 2.0:
        t_s += 0.05
        command = search.command(telemetry(t_s, 0.5, 1.5, -0.2))
    assert command.pitch == 0.0 and command.vz == pytest.approx(0.0, abs=1e-9)
    assert command.yaw_rate == pytest.approx(0.0, abs=1e-9)
    assert search.left_s(4.0) == pytest.approx(6.0) and not search.over(9.9) and search.over(10.0)


def test_the_search_holds_the_height_when_the_distance_is_unknown() -> None:
    last = LastSeen(0.0, 0.0, 0.3, 1.2, None)
    search = OrbitSearch(last, 0.0, search_s=5, backoff_m=0, min_altitude_m=0.3, max_altitude_m=3)
    command = search.command(telemetry(0.0, 0.0, 1.2, 0.0))
    assert command.vz == pytest.approx(0.0) and command.pitch == 0.0


def orbiting_autopilot(frame: bool = False) -> Autopilot:
    room = Room(x_m=-0.8)
    autopilot = Autopilot()
    autopilot.select(room.box())
    autopilot.start_orbit(OrbitPlan(frame=frame), room.box(), H)
    box = room.box()
    autopilot.update(TrackResult(box, 30.0, True, (box.cx, box.cy)), room.telemetry(0.0), W, H, 0.0)
    return autopilot


def test_during_a_search_the_target_counts_as_found_after_five_good_frames_in_a_row() -> None:
    watch = OrbitWatch()
    assert watch.seen(True)  # no search: at once
    autopilot = orbiting_autopilot()
    assert watch.lost(autopilot, 1.0) is not None and watch.search is not None
    assert [watch.seen(ok) for ok in (True, True, True, False, True, True, True, True)] == [
        False,
        False,
        False,
        False,
        False,
        False,
        False,
        False,
    ]
    assert watch.seen(True)  # the fifth in a row


def test_a_loss_while_framing_is_not_told_as_one_after_circling() -> None:
    autopilot = orbiting_autopilot(frame=True)
    status = autopilot.orbit_status()
    assert status is not None and status.phase is OrbitPhase.FRAMING
    said = OrbitWatch().lost(autopilot, 1.0)
    assert said is not None and said.startswith("Lost the target while framing it")
    assert "degrees" not in said and "stopped circling" not in said


def test_a_second_loss_where_the_orbit_went_on_passes_the_obstacle_before_searching() -> None:
    watch = OrbitWatch()
    autopilot = orbiting_autopilot()
    circling = PartialCommand(-0.1, 0.05, 0.0, 0.12)
    first = watch.lost(autopilot, 1.0, circling)
    assert first is not None and "stopped circling" in first
    assert watch.search is not None and watch.search.coast is None
    assert watch.found(autopilot) is not None
    again = watch.lost(autopilot, 2.0, circling)
    assert again is not None and "something is in the way" in again
    search = watch.search
    # The fence has not placed the target yet: no band, so the shorter pass.
    fence = autopilot.fence
    assert fence is not None and fence.target_m is None
    assert search is not None and search.total_s == search.search_s + UNFENCED_COAST_S
    assert UNFENCED_COAST_S < COAST_S
    coast = search.command(Room(x_m=-0.8).telemetry(3.0))
    assert (coast.roll, coast.pitch, coast.vz, coast.yaw_rate) == (-0.1, 0.0, 0.0, 0.12)
    after = search.command(Room(x_m=-0.8).telemetry(2.0 + UNFENCED_COAST_S + 0.1))
    assert after.roll == 0.0  # then it stops circling and searches
    # Once the fence has placed the target, a pass (facing it, in the band) may go on
    # for longer.
    fence.target_m = (0.0, 0.0)
    assert watch.found(autopilot) is not None
    assert watch.lost(autopilot, 3.0, circling) is not None
    fenced = watch.search
    assert fenced is not None and fenced.total_s == fenced.search_s + COAST_S


def test_the_odometer_turns_the_body_velocity_by_the_heading_and_integrates_it() -> None:
    odometer = Odometer()
    heading = math.pi / 2  # facing north: forward is +y, left is -x
    for i in range(11):
        odometer.update(
            Telemetry(i / 10, DroneState.FLYING, 80.0, 1.0, yaw_rad=heading, vx_m_s=1.0, vy_m_s=0.5)
        )
    assert odometer.position_m == pytest.approx((-0.5, 1.0))
    # A repeated or older sample adds nothing; a gap over 0.5 s is not integrated across.
    odometer.update(Telemetry(0.5, DroneState.FLYING, 80.0, 1.0, yaw_rad=heading, vx_m_s=9.0))
    odometer.update(Telemetry(3.0, DroneState.FLYING, 80.0, 1.0, yaw_rad=heading, vx_m_s=9.0))
    assert odometer.position_m == pytest.approx((-0.5, 1.0))


def test_the_search_flies_back_to_where_the_target_was_seen_and_backs_off_from_there() -> None:
    # The drone saw the target due east (heading 0) from (-0.9, -0.3); it has slid on to
    # (-0.9, 0.1) and turned 0.4 rad, where something hides the target.
    room = Room(x_m=-0.9, y_m=0.1, heading_rad=0.4)
    odometer = Odometer()
    start = (room.x_m, room.y_m)
    odometer.x_m, odometer.y_m = start
    last = LastSeen(0.0, 0.0, 0.0, 1.0, 0.9, position_m=(-0.9, -0.3))
    search = OrbitSearch(
        last,
        0.0,
        search_s=10.0,
        backoff_m=0.3,
        min_altitude_m=0.3,
        max_altitude_m=3.0,
        odometer=odometer,
    )
    t_s = 0.0
    while t_s < 8.0:
        command = search.command(room.telemetry(t_s))
        room.fly(command.roll or 0.0, command.pitch or 0.0, command.yaw_rate or 0.0, 1 / 30)
        t_s += 1 / 30
    # Back where it saw the target, 0.3 m further from it, facing it again.
    assert search.goal_m == pytest.approx((-1.2, -0.3))
    assert math.hypot(room.x_m + 1.2, room.y_m + 0.3) < 0.08
    assert abs(wrap_angle_rad(room.heading_rad)) < 0.05
    # The odometer followed the drone (the room's velocities are exact).
    assert odometer.position_m == pytest.approx((room.x_m, room.y_m), abs=0.03)


def fly_orbit_past_an_obstacle(
    hidden_deg: tuple[float, float], seconds: float = 120.0, *, sticky: bool = False
) -> tuple[Autopilot, OrbitWatch, Room, list[str], float]:
    """An orbit from far away, as the flight runs it with its watch, while the target is
    hidden from the drone between these two azimuths round it (degrees, counter-
    clockwise, 0 east). sticky: a tracker that, once lost, finds the target again only
    when started afresh on it (`OrbitWatch.reselect`). Returns the autopilot, the
    watch, the room, what the watch said and how close the drone came to what hides
    the target."""
    room = Room()
    autopilot = Autopilot()
    watch = OrbitWatch()
    autopilot.select(room.box())
    autopilot.start_orbit(OrbitPlan(speed_deg_s=15), room.box(), H)
    said: list[str] = []
    lost = False
    last_command: PartialCommand | None = None
    low, high = (math.radians(a) for a in hidden_deg)
    middle = (low + high) / 2
    # Something standing 0.3 m from the target in the middle of the hidden arc.
    obstacle = (0.3 * math.cos(middle), 0.3 * math.sin(middle))
    nearest_m = math.inf
    stuck = False
    t_s, dt_s = 0.0, 1 / 30
    while t_s < seconds:
        azimuth = math.atan2(room.y_m, room.x_m)
        hidden = abs(wrap_angle_rad(azimuth - middle)) < (high - low) / 2
        stuck = sticky and (stuck or hidden)
        box = room.box()
        found = watch.seen(not hidden and not stuck)
        telemetry = room.telemetry(t_s)
        if lost and found:
            lost = False
            said.append(watch.found(autopilot) or "")
        elif hidden and not lost:
            lost = True
            said.append(watch.lost(autopilot, t_s, last_command) or "")
        if lost:
            search = watch.search
            assert search is not None
            if search.over(t_s):
                said.append("gave up")
                break
            fresh = watch.reselect(autopilot, telemetry, (W, H))
            if fresh is not None and fresh.iou(box) > 0.3:
                stuck = False
            command = watch.command(telemetry)
            assert command is not None
        else:
            out = autopilot.update(
                TrackResult(box, 30.0, True, (box.cx, box.cy)), telemetry, W, H, t_s
            )
            if out.orbit_done:
                break
            command = last_command = out.command
        nearest_m = min(nearest_m, math.dist((room.x_m, room.y_m), obstacle))
        room.fly(command.roll or 0.0, command.pitch or 0.0, command.yaw_rate or 0.0, dt_s)
        t_s += dt_s
    return autopilot, watch, room, said, nearest_m


def test_an_obstacle_that_hides_the_target_for_a_moment_is_searched_past_and_the_orbit_ends() -> (
    None
):
    # Counter-clockwise from the west, the target is hidden a quarter of the way round.
    autopilot, _, room, said, nearest_m = fly_orbit_past_an_obstacle((-100.0, -80.0))
    assert autopilot.orbit is not None and autopilot.orbit_status() is not None
    status = autopilot.orbit_status()
    assert status is not None and status.turned_deg >= 360.0, said
    assert any("stopped circling" in text for text in said), said
    assert any("something is in the way" in text for text in said), said
    assert sum("Found the target again" in text for text in said) >= 2, said
    # It never flew into what hid the target, nor left the orbit's radius.
    want_m = FOCAL_PX * 0.22 / (OrbitParams().framing_frac * H)
    assert nearest_m > want_m - 0.3 - 0.1
    assert 0.8 * want_m < room.distance_m < 1.2 * want_m
    # The range still knows where the target is after the searches' flying.
    reckoned = autopilot.ranges.dead_reckoned_m()
    assert reckoned is not None and reckoned == pytest.approx(room.distance_m, abs=0.1)
    # And where it stands: a box on it can be the target, one 30 degrees off cannot.
    box = room.box()
    off = BoxPx.from_center(box.cx + FOCAL_PX * math.tan(math.radians(30)), box.cy, box.w, box.h)
    assert autopilot.plausible(box, room.telemetry(0.0), W)
    assert not autopilot.plausible(off, room.telemetry(0.0), W)


def test_a_tracker_that_cannot_find_the_target_again_is_started_afresh_where_it_saw_it() -> None:
    # A tracker that loses the target for a moment (a new background) and never finds
    # it again by itself: the search, back where it saw the target, starts it afresh.
    _, _, _, said, _ = fly_orbit_past_an_obstacle((-31.0, -29.0), sticky=True)
    assert "stopped circling" in said[0], said
    assert "Found the target again" in said[1], said


def test_what_a_search_flew_is_added_to_the_distance_flown() -> None:
    autopilot = Autopilot()
    room = Room(x_m=-3.0)
    autopilot.select(room.box())
    for i in range(90):  # towards the target at 0.5 m/s: the range fit is well posed
        room.vx_m_s = 0.5
        room.x_m += 0.5 / 30
        box = room.box()
        result = TrackResult(box, 30.0, True, (box.cx, box.cy))
        autopilot.update(result, room.telemetry(i / 30), W, H, i / 30)
    autopilot.ranges.freeze_fit()
    before = autopilot.ranges.dead_reckoned_m()
    assert before == pytest.approx(room.distance_m, abs=0.05)
    # An orbit's search backs off 0.4 m, unseen by any tracked frame (the odometer
    # sees it).
    autopilot.start_orbit(OrbitPlan(frame=False), room.box(), H)
    autopilot.pause_orbit()
    autopilot.odometer.x_m -= 0.4
    autopilot.resume_orbit()
    after = autopilot.ranges.dead_reckoned_m()
    assert after is not None and before is not None and after - before == pytest.approx(0.4)


def test_the_fence_places_the_target_from_the_circling_and_keeps_the_drone_in_its_band() -> None:
    fence = OrbitFence(FenceParams(learn_s=1.0, band_m=0.25), max_radius_m=1.0)
    # Circling 0.8 m round a target at (2, 1), facing it: placed after learn_s.
    for i in range(40):
        a = i * 0.02
        here = (2.0 + 0.8 * math.cos(a), 1.0 + 0.8 * math.sin(a))
        fence.learn(1 / 30, here, a + math.pi, 0.8)
    assert fence.target_m == pytest.approx((2.0, 1.0), abs=1e-6)
    assert fence.radius_m == pytest.approx(0.8)
    assert fence.push((2.8, 1.0), math.pi) is None  # on the circle
    # Drawn 0.4 m too far east, facing north (a tracker off the target): back west,
    # which is to the drone's left (roll > 0), nothing forward.
    roll, pitch = fence.push((3.2, 1.0), math.pi / 2) or (0.0, 0.0)
    assert roll > 0 and pitch == pytest.approx(0.0, abs=1e-9)
    # Drawn in, facing the target: back off.
    roll, pitch = fence.push((2.3, 1.0), math.pi) or (0.0, 0.0)
    assert pitch < 0 and roll == pytest.approx(0.0, abs=1e-9)
    # Never past the radius limit, even where the learnt band would allow it.
    wide = OrbitFence(FenceParams(learn_s=0.1, band_m=0.5), max_radius_m=1.0)
    for _ in range(4):
        wide.learn(1 / 30, (2.9, 1.0), math.pi, 0.9)
    assert wide.push((3.1, 1.0), math.pi) is not None
    # A box seen 30 degrees off the target's bearing is something else.
    assert fence.plausible((2.8, 1.0), math.pi + math.radians(5))
    assert not fence.plausible((2.8, 1.0), math.pi + math.radians(30))
    assert OrbitFence(FenceParams(), 1.0).plausible((0.0, 0.0), 1.0)  # not placed yet
    with pytest.raises(ValueError, match="band_m"):
        FenceParams(band_m=0.0)


@pytest.mark.parametrize("scale", [1.8, 0.5])
def test_a_tracker_whose_box_goes_wrong_mid_orbit_is_held_inside_the_fence(scale: float) -> None:
    # From 12 s on the box is `scale` times the target's (a loose box that grows onto
    # the background, or shrinks onto a patch of it): the distance hold alone would fly
    # the drone out to a wall or into the target.
    room = Room(x_m=-0.7)
    autopilot = Autopilot()
    autopilot.select(room.box())
    autopilot.start_orbit(OrbitPlan(frame=False, speed_deg_s=15), room.box(), H)
    t_s, dt_s, farthest_m, nearest_m = 0.0, 1 / 30, 0.0, math.inf
    while t_s < 40.0:
        box = room.box()
        if t_s > 12.0:
            box = BoxPx.from_center(box.cx, box.cy, box.w * scale, box.h * scale)
        result = TrackResult(box, 30.0, True, (box.cx, box.cy))
        out = autopilot.update(result, room.telemetry(t_s), W, H, t_s)
        cmd = out.command
        room.fly(cmd.roll or 0.0, cmd.pitch or 0.0, cmd.yaw_rate or 0.0, dt_s)
        farthest_m = max(farthest_m, room.distance_m)
        nearest_m = min(nearest_m, room.distance_m)
        t_s += dt_s
    fence = autopilot.fence
    assert fence is not None and fence.target_m is not None
    # The target, at the room's origin, is 0.7 m east of where the odometer started.
    assert fence.target_m == pytest.approx((0.7, 0.0), abs=0.1)
    # Within the band (0.25 m) round the radius it learnt, and the radius limit.
    assert farthest_m < min(1.0, 0.7 + 0.25) + 0.1
    assert nearest_m > 0.7 - 0.25 - 0.1


def test_a_find_on_the_way_back_to_where_the_target_was_seen_does_not_count_yet() -> None:
    # On the way back the drone crosses what hid the target: a tracker may take it for
    # the target. Finds count once the drone is back (or ARRIVE_S on), at once past it.
    odometer = Odometer()
    odometer.x_m = 0.5
    last = LastSeen(0.0, 0.0, 0.0, 1.0, 0.9, position_m=(0.0, 0.0))

    def search_from(odometer: Odometer, coast: PartialCommand | None = None) -> OrbitSearch:
        return OrbitSearch(
            last, 0.0, search_s=10.0, backoff_m=0.0, min_altitude_m=0.3, max_altitude_m=3.0,
            coast=coast, coast_s=4.0, odometer=odometer,
        )  # fmt: skip

    search = search_from(odometer)
    search.command(telemetry(0.1, 0.0, 1.0, 0.0))
    assert not search.ready(0.1)
    watch = OrbitWatch()
    watch.search = search
    assert not any(watch.seen(True, 0.1) for _ in range(10))
    odometer.x_m = 0.0  # back there, facing the same way
    search.command(telemetry(0.2, 0.0, 1.0, 0.0))
    assert search.ready(0.2)
    assert search_from(Odometer()).ready(ARRIVE_S)
    # Past an obstacle, once the blind pass is over (behind it a tracker is likely to
    # take the obstacle for the target).
    passing = search_from(odometer, PartialCommand(0.1, 0.0, 0.0, 0.1))
    assert not passing.ready(0.0) and passing.ready(4.0)


def test_the_blind_pass_circles_facing_the_target_until_it_has_gone_its_angle_round() -> None:
    # The fence placed the target at the origin, 0.9 m east of the drone; the orbit's
    # strafe (roll < 0: to the right, counter-clockwise) carries the drone round it.
    room = Room(x_m=-0.9)
    odometer = Odometer()
    odometer.x_m = room.x_m
    fence = OrbitFence(FenceParams(), max_radius_m=1.0)
    fence.target_m, fence.radius_m = (0.0, 0.0), 0.9
    last = LastSeen(0.0, 0.0, 0.0, 1.0, 0.9, position_m=(room.x_m, 0.0))
    search = OrbitSearch(
        last, 0.0, search_s=10.0, backoff_m=0.0, min_altitude_m=0.3, max_altitude_m=3.0,
        coast=PartialCommand(-0.08, 0.0, 0.0, 0.0), coast_s=COAST_S,
        pass_rad=math.radians(30.0), odometer=odometer, fence=fence,
    )  # fmt: skip
    t_s, dt_s, worst_deg, widest_m = 0.0, 1 / 30, 0.0, 0.0
    while search.coasting(t_s):
        command = search.command(room.telemetry(t_s))
        towards = math.atan2(-room.y_m, -room.x_m)
        worst_deg = max(worst_deg, abs(math.degrees(wrap_angle_rad(towards - room.heading_rad))))
        widest_m = max(widest_m, abs(room.distance_m - 0.9))
        room.fly(command.roll or 0.0, command.pitch or 0.0, command.yaw_rate or 0.0, dt_s)
        t_s += dt_s
    azimuth_deg = math.degrees(math.atan2(room.y_m, room.x_m))
    assert -150.0 + 1.0 > azimuth_deg > -150.0 - 5.0  # 30 degrees round, from the west
    assert t_s < COAST_S and search.coast_end_s == pytest.approx(t_s, abs=dt_s)
    assert search.total_s == pytest.approx(t_s + 10.0, abs=dt_s)
    assert worst_deg < 10.0 and widest_m < 0.25  # facing it, on the fence's circle
    # Then it searches: it hovers there (no more strafe) and finds count.
    assert search.ready(t_s)
    after = search.command(room.telemetry(t_s))
    assert abs(after.roll or 0.0) < 0.08


def test_the_centring_never_turns_the_circling_much_faster_than_its_speed() -> None:
    # From 10 s to 14 s the box sits 40 px towards the way the orbit turns (a strafe
    # too fast for the turn shows so): turning after it would fly past sides of the
    # target faster than one photo a second photographs them.
    room = Room(x_m=-0.8)
    autopilot = Autopilot()
    autopilot.select(room.box())
    plan = OrbitPlan(frame=False)
    autopilot.start_orbit(plan, room.box(), H)
    t_s, dt_s, fastest_deg_s = 0.0, 1 / 30, 0.0
    while t_s < 20.0:
        box = room.box()
        if 10.0 < t_s < 14.0:
            box = BoxPx.from_center(box.cx - 40.0, box.cy, box.w, box.h)
        out = autopilot.update(
            TrackResult(box, 30.0, True, (box.cx, box.cy)), room.telemetry(t_s), W, H, t_s
        )
        cmd = out.command
        fastest_deg_s = max(fastest_deg_s, (cmd.yaw_rate or 0.0) * 100.0)
        room.fly(cmd.roll or 0.0, cmd.pitch or 0.0, cmd.yaw_rate or 0.0, dt_s)
        t_s += dt_s
    assert plan.speed_deg_s < fastest_deg_s <= MAX_TURN_FACTOR * plan.speed_deg_s + 1e-6
