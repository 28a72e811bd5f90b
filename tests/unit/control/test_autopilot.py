"""The autopilot: signs, the distance guard and the orbit, on a small kinematic model."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.control.autopilot import (
    TOO_CLOSE_WARNING,
    Autopilot,
    AutopilotParams,
    OrbitDirection,
    OrbitPlan,
    centroid_errors,
)
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.geometry import BoxPx, wrap_angle_rad
from sketchpilot.vision.tracker import TrackResult

W, H = 640, 360


def track(box: BoxPx, ok: bool = True) -> TrackResult:
    return TrackResult(box, psr=30.0 if ok else 3.0, ok=ok, peak_px=(box.cx, box.cy))


def telemetry(time_s: float = 0.0, altitude_m: float = 1.0, yaw_rad: float = 0.0) -> Telemetry:
    return Telemetry(time_s, DroneState.FLYING, 80.0, altitude_m, yaw_rad=yaw_rad)


def selected(box: BoxPx, params: AutopilotParams | None = None) -> Autopilot:
    autopilot = Autopilot(params)
    autopilot.select(box)
    return autopilot


def test_errors_are_the_papers_normalised_centroid_offsets() -> None:
    box = BoxPx.from_center(480, 90, 40, 40)
    assert centroid_errors(box, W, H) == pytest.approx((0.25, -0.25))


def test_a_target_right_of_centre_turns_the_drone_right() -> None:
    box = BoxPx.from_center(500, 180, 40, 40)
    out = selected(box).update(track(box), telemetry(), W, H, 0.0)
    assert out.error_x > 0
    assert out.command.yaw_rate is not None and out.command.yaw_rate < 0


def test_a_target_left_of_centre_turns_the_drone_left() -> None:
    box = BoxPx.from_center(100, 180, 40, 40)
    out = selected(box).update(track(box), telemetry(), W, H, 0.0)
    assert out.command.yaw_rate is not None and out.command.yaw_rate > 0


def test_a_target_below_centre_makes_the_drone_descend_and_above_climb() -> None:
    below = BoxPx.from_center(320, 300, 40, 40)
    above = BoxPx.from_center(320, 40, 40, 40)
    down = selected(below).update(track(below), telemetry(), W, H, 0.0).command.vz
    up = selected(above).update(track(above), telemetry(), W, H, 0.0).command.vz
    assert down is not None and down < 0
    assert up is not None and up > 0


def test_tracking_owns_yaw_and_altitude_and_leaves_translation_to_the_pilot() -> None:
    box = BoxPx.from_center(320, 180, 40, 40)
    out = selected(box).update(track(box), telemetry(), W, H, 0.0)
    assert out.command.roll is None and out.command.pitch is None
    assert out.command.yaw_rate == 0.0 and out.command.vz == 0.0
    assert not out.too_close and out.warning is None


@dataclass
class YawWorld:
    """A camera that only turns: the target sits at a fixed world bearing."""

    hfov_rad: float = math.radians(90)
    max_yaw_rate_rad_s: float = math.radians(100)
    heading_rad: float = 0.0
    target_bearing_rad: float = math.radians(30)

    def box(self) -> BoxPx:
        focal_px = W / 2 / math.tan(self.hfov_rad / 2)
        # Target left of the heading (positive relative bearing) appears left of centre.
        relative = wrap_angle_rad(self.target_bearing_rad - self.heading_rad)
        return BoxPx.from_center(W / 2 - focal_px * math.tan(relative), H / 2, 40, 40)

    def fly(self, yaw_rate: float, dt_s: float) -> None:
        self.heading_rad += yaw_rate * self.max_yaw_rate_rad_s * dt_s


def test_the_loop_turns_towards_the_target_and_settles_on_it() -> None:
    for bearing_deg in (30.0, -30.0):
        world = YawWorld(target_bearing_rad=math.radians(bearing_deg))
        autopilot = selected(world.box())
        gaps = []
        dt_s = 1 / 30
        for i in range(30 * 20):
            out = autopilot.update(track(world.box()), telemetry(), W, H, i * dt_s)
            assert out.command.yaw_rate is not None
            world.fly(out.command.yaw_rate, dt_s)
            gaps.append(abs(wrap_angle_rad(world.target_bearing_rad - world.heading_rad)))
        # Never turns away: the gap to the target only shrinks.
        assert all(b <= a + 1e-9 for a, b in itertools.pairwise(gaps))
        assert gaps[-1] < math.radians(1.0)


def test_a_target_taller_than_the_limit_blocks_forward_motion_and_backs_off() -> None:
    params = AutopilotParams(too_close_height_frac=0.5, backoff_pitch=0.1)
    small = BoxPx.from_center(320, 180, 100, 100)
    big = BoxPx.from_center(320, 180, 200, 190)
    autopilot = selected(small, params)
    # 190 px of 360 is above half the image height; growth 1.9 is under the default 2.
    out = autopilot.update(track(big), telemetry(), W, H, 0.0)
    assert out.too_close and out.warning == TOO_CLOSE_WARNING
    assert out.command.pitch == -0.1


def test_a_target_grown_past_its_ratio_at_selection_trips_the_guard() -> None:
    params = AutopilotParams(too_close_height_frac=1.0, too_close_growth=1.5)
    autopilot = selected(BoxPx.from_center(320, 180, 40, 40), params)
    out = autopilot.update(track(BoxPx.from_center(320, 180, 64, 64)), telemetry(), W, H, 0.0)
    assert out.too_close and out.command.pitch is not None and out.command.pitch < 0


def test_the_guard_releases_only_well_below_its_limit() -> None:
    params = AutopilotParams(too_close_height_frac=0.5, too_close_growth=100, guard_release=0.9)
    autopilot = selected(BoxPx.from_center(320, 180, 40, 40), params)

    def at(height_px: float, time_s: float) -> bool:
        box = BoxPx.from_center(320, 180, height_px, height_px)
        return autopilot.update(track(box), telemetry(), W, H, time_s).too_close

    assert not at(170, 0.0)
    assert at(181, 0.1)
    assert at(170, 0.2)  # 0.94 of the limit: still too close
    assert not at(160, 0.3)  # 0.89 of the limit: released
    assert autopilot.update(track(BoxPx(0, 0, 9, 9)), telemetry(), W, H, 0.4).warning is None


def test_a_lost_result_gives_hover_on_every_axis() -> None:
    box = BoxPx.from_center(500, 300, 40, 40)
    out = selected(box).update(track(box, ok=False), telemetry(), W, H, 0.0)
    assert out.command.as_tuple() == (0.0, 0.0, 0.0, 0.0)


def test_the_autopilot_never_descends_below_its_minimum_altitude() -> None:
    params = AutopilotParams(min_altitude_m=0.5)
    box = BoxPx.from_center(320, 340, 40, 40)
    out = selected(box, params).update(track(box), telemetry(altitude_m=0.4), W, H, 0.0)
    assert out.command.vz == 0.0


def test_the_same_frame_twice_gives_the_same_decision() -> None:
    box = BoxPx.from_center(400, 180, 40, 40)
    autopilot = selected(box)
    first = autopilot.update(track(box), telemetry(), W, H, 1.0)
    again = autopilot.update(track(BoxPx.from_center(100, 100, 9, 9)), telemetry(), W, H, 1.0)
    assert again == first


def test_an_orbit_to_the_right_strafes_right_and_turns_left() -> None:
    box = BoxPx.from_center(320, 180, 60, 60)
    for direction, sign in ((OrbitDirection.RIGHT, 1), (OrbitDirection.LEFT, -1)):
        autopilot = selected(box)
        autopilot.start_orbit(OrbitPlan(speed_deg_s=10, direction=direction, frame=False), box, H)
        for t_s in (0.0, 0.5, 1.0):
            out = autopilot.update(track(box), telemetry(), W, H, t_s)
            assert out.command.roll is not None and sign * out.command.roll < 0
        assert out.command.yaw_rate is not None and sign * out.command.yaw_rate > 0


def test_the_orbit_holds_distance_from_the_boxs_scale() -> None:
    ref = BoxPx.from_center(320, 180, 60, 60)
    autopilot = selected(ref)
    autopilot.start_orbit(OrbitPlan(frame=False), ref, H)
    far = autopilot.update(track(BoxPx.from_center(320, 180, 50, 50)), None, W, H, 0.0)
    autopilot.start_orbit(OrbitPlan(frame=False), ref, H)
    near = autopilot.update(track(BoxPx.from_center(320, 180, 75, 75)), None, W, H, 0.0)
    assert far.command.pitch is not None and far.command.pitch > 0
    assert near.command.pitch is not None and near.command.pitch < 0


def test_the_orbit_counts_the_heading_turn_and_says_when_it_is_done() -> None:
    box = BoxPx.from_center(320, 180, 60, 60)
    autopilot = selected(box)
    autopilot.start_orbit(OrbitPlan(angle_deg=90, frame=False), box, H)
    outs = [
        autopilot.update(track(box), telemetry(yaw_rad=wrap_angle_rad(math.radians(d))), W, H, d)
        for d in range(0, 200, 10)
    ]
    turned = [o.orbit_turned_deg for o in outs]
    assert turned[9] == pytest.approx(90.0)
    assert [o.orbit_done for o in outs].index(True) == 9
    assert turned[-1] == pytest.approx(190.0)  # across the +-180 degree wrap


@dataclass
class PlanarWorld:
    """A drone in the plane around a target at the origin; commands map to velocities."""

    x_m: float = -2.0
    y_m: float = 0.0
    heading_rad: float = 0.0
    max_speed_m_s: float = 2.0
    max_yaw_rate_rad_s: float = math.radians(100)
    hfov_rad: float = math.radians(90)
    target_size_m: float = 0.3

    def box(self) -> BoxPx:
        focal_px = W / 2 / math.tan(self.hfov_rad / 2)
        distance_m = math.hypot(self.x_m, self.y_m)
        relative = wrap_angle_rad(math.atan2(-self.y_m, -self.x_m) - self.heading_rad)
        size_px = focal_px * self.target_size_m / distance_m
        return BoxPx.from_center(W / 2 - focal_px * math.tan(relative), H / 2, size_px, size_px)

    def fly(self, roll: float, pitch: float, yaw_rate: float, dt_s: float) -> None:
        forward, left = pitch * self.max_speed_m_s, roll * self.max_speed_m_s
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        self.x_m += (forward * c - left * s) * dt_s
        self.y_m += (forward * s + left * c) * dt_s
        self.heading_rad += yaw_rate * self.max_yaw_rate_rad_s * dt_s

    def azimuth_rad(self) -> float:
        return math.atan2(self.y_m, self.x_m)


@pytest.mark.parametrize("direction", list(OrbitDirection))
def test_an_orbit_circles_the_target_at_its_distance_keeping_it_centred(
    direction: OrbitDirection,
) -> None:
    world = PlanarWorld()
    autopilot = selected(world.box())
    plan = OrbitPlan(speed_deg_s=15, direction=direction, angle_deg=360, frame=False)
    autopilot.start_orbit(plan, world.box(), H)
    dt_s, t_s = 1 / 30, 0.0
    travelled_rad, last_azimuth = 0.0, world.azimuth_rad()
    errors, distances = [], []
    done_at_s = None
    while t_s < 40.0 and done_at_s is None:
        out = autopilot.update(
            track(world.box()), telemetry(t_s, yaw_rad=world.heading_rad), W, H, t_s
        )
        cmd = out.command
        assert None not in cmd.as_tuple()
        world.fly(cmd.roll or 0.0, cmd.pitch or 0.0, cmd.yaw_rate or 0.0, dt_s)
        travelled_rad += wrap_angle_rad(world.azimuth_rad() - last_azimuth)
        last_azimuth = world.azimuth_rad()
        errors.append(abs(out.error_x))
        distances.append(math.hypot(world.x_m, world.y_m))
        if out.orbit_done:
            done_at_s = t_s
        t_s += dt_s
    assert done_at_s is not None
    # Right goes counter-clockwise seen from above (azimuth grows), left clockwise.
    assert direction.sign * math.degrees(travelled_rad) == pytest.approx(360, abs=15)
    assert done_at_s == pytest.approx(360 / 15, rel=0.15)
    # The strafe needs a few seconds to find its speed; then the target stays centred.
    assert max(errors) < 0.1
    assert max(errors[150:]) < 0.03
    assert min(distances) > 1.8 and max(distances) < 2.2


@pytest.mark.parametrize(
    "kwargs",
    [
        {"speed_deg_s": 0.0},
        {"speed_deg_s": 90.0},
        {"speed_deg_s": math.nan},
        {"angle_deg": -10.0},
        {"direction": "up"},
    ],
)
def test_a_bad_orbit_plan_is_refused(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        OrbitPlan(**kwargs)  # type: ignore[arg-type]


def test_bad_autopilot_params_are_refused() -> None:
    with pytest.raises(ValueError, match="too_close_height_frac"):
        AutopilotParams(too_close_height_frac=0.0)
    with pytest.raises(ValueError, match="max_altitude_m"):
        AutopilotParams(min_altitude_m=2.0, max_altitude_m=1.0)


def test_updating_or_orbiting_before_a_selection_is_refused() -> None:
    box = BoxPx(0, 0, 10, 10)
    with pytest.raises(ValueError, match="select a target"):
        Autopilot().update(track(box), None, W, H, 0.0)
    with pytest.raises(ValueError, match="select a target"):
        Autopilot().start_orbit(OrbitPlan(), box, H)


def test_an_empty_image_size_is_refused() -> None:
    box = BoxPx(0, 0, 10, 10)
    with pytest.raises(ValueError, match="image size"):
        selected(box).update(track(box), None, 0, H, 0.0)


def test_the_papers_gains_are_one_call_away() -> None:
    paper = AutopilotParams.paper()
    assert (paper.yaw.kp, paper.yaw.kd, paper.vz.kp, paper.vz.kd) == (0.25, 0.25, 0.25, 0.25)
    assert paper.yaw_feedforward == 0.0


def test_a_fast_growing_box_trips_the_guard_before_it_reaches_the_limit() -> None:
    params = AutopilotParams(too_close_height_frac=0.5, too_close_growth=100, guard_lookahead_s=0.6)
    steady, fast = selected(BoxPx(0, 0, 50, 50), params), selected(BoxPx(0, 0, 50, 50), params)
    # Both end at 160 px (under the 180 px limit); one grew 10 px/s, the other 100 px/s.
    for i, h in enumerate((150.0, 151.0, 152.0, 153.0, 154.0, 155.0, 156.0, 157.0, 158.0, 160.0)):
        slow_out = steady.update(track(BoxPx(0, 0, h, h)), telemetry(), W, H, i * 0.1)
    for i, h in enumerate((70.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 150.0, 160.0)):
        fast_out = fast.update(track(BoxPx(0, 0, h, h)), telemetry(), W, H, i * 0.1)
    assert not slow_out.too_close
    assert fast_out.too_close


def test_the_guard_brakes_harder_while_the_drone_still_moves_forward() -> None:
    params = AutopilotParams(too_close_height_frac=0.5, backoff_pitch=0.1, brake_per_m_s=0.5)
    big = BoxPx.from_center(320, 180, 200, 200)
    still = selected(BoxPx(0, 0, 100, 100), params).update(track(big), telemetry(), W, H, 0.0)
    moving = Telemetry(0.0, DroneState.FLYING, 80.0, 1.0, vx_m_s=0.8)
    rushing = selected(BoxPx(0, 0, 100, 100), params).update(track(big), moving, W, H, 0.0)
    assert still.command.pitch == pytest.approx(-0.1)
    assert rushing.command.pitch == pytest.approx(-0.5)


def test_pitching_forward_does_not_make_the_drone_climb() -> None:
    # Nose down by 0.12 rad: a target level with the drone shows above the centre.
    focal_px = W / 2 / math.tan(math.radians(80) / 2)
    shown_y = H / 2 - focal_px * math.tan(0.12)
    box = BoxPx.from_center(320, shown_y, 40, 40)
    pitched = Telemetry(0.0, DroneState.FLYING, 80.0, 1.0, pitch_rad=0.12)
    out = selected(box).update(track(box), pitched, W, H, 0.0)
    assert out.error_y < -0.1
    assert out.command.vz == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize(("feedforward", "limit"), [(1.0, 0.02), (0.0, 1.0)])
def test_the_targets_bearing_rate_is_fed_forward_while_the_pilot_strafes(
    feedforward: float, limit: float
) -> None:
    world = PlanarWorld(hfov_rad=math.radians(80))
    autopilot = selected(world.box(), AutopilotParams(yaw_feedforward=feedforward))
    dt_s, errors = 1 / 30, []
    for i in range(30 * 8):
        out = autopilot.update(
            track(world.box()), telemetry(i * dt_s, yaw_rad=world.heading_rad), W, H, i * dt_s
        )
        world.fly(-0.15, 0.0, out.command.yaw_rate or 0.0, dt_s)  # strafe right
        errors.append(abs(out.error_x))
    settled = max(errors[-60:])
    assert settled < limit
    if feedforward == 0.0:
        assert settled > 0.05  # the plain PD lags behind the strafing target


@given(
    boxes=st.lists(
        st.tuples(
            st.floats(-2000, 2000),
            st.floats(-2000, 2000),
            st.floats(0.5, 2000),
            st.floats(0.5, 2000),
            st.booleans(),
        ),
        min_size=1,
        max_size=30,
    ),
    pitch_rad=st.floats(-0.5, 0.5),
    yaw_rad=st.floats(-10, 10),
    orbit=st.booleans(),
)
def test_any_tracked_boxes_give_commands_inside_the_command_range(
    boxes: list[tuple[float, float, float, float, bool]],
    pitch_rad: float,
    yaw_rad: float,
    orbit: bool,
) -> None:
    autopilot = selected(BoxPx(100, 100, 40, 40))
    if orbit:
        autopilot.start_orbit(OrbitPlan(speed_deg_s=30), BoxPx(100, 100, 40, 40), H)
    for i, (x, y, w, h, ok) in enumerate(boxes):
        tel = Telemetry(
            i * 0.03, DroneState.FLYING, 50.0, 1.0, pitch_rad=pitch_rad, yaw_rad=yaw_rad
        )
        out = autopilot.update(track(BoxPx(x, y, w, h), ok=ok), tel, W, H, i * 0.03)
        for value in out.command.as_tuple():
            assert value is None or (math.isfinite(value) and -1.0 <= value <= 1.0)
