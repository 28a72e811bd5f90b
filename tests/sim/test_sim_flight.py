"""Closed-loop flights of the simulated drone (physics only, simulated time).

Each test flies SimWorld on simulated time, sending commands at 100 Hz as the control
loop does, and asserts outcomes: heights, displacements in the drone's own frame, hold
accuracy, speed limits, crashes and recovery.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import pytest

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState
from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import Pose
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.engine import SimWorld

CONTROL_DT_S = 0.01
# A clear lane across the default room: nothing within 1 m of y = 1.5 between the walls.
LANE_START = Pose(-3.4, 1.5, 1.2, 0.0)


def fly(world: SimWorld, command: Command, duration_s: float) -> list[Pose]:
    """Send `command` at 100 Hz for `duration_s`; the poses seen after each tick."""
    poses = []
    end = world.time_s + duration_s
    while world.time_s < end - 1e-9:
        world.send(command)
        world.advance_to(world.time_s + CONTROL_DT_S)
        poses.append(world.pose)
    return poses


def physics_world(**changes: object) -> SimWorld:
    return SimWorld(dataclasses.replace(SimConfig(render=False), **changes))  # type: ignore[arg-type]


def test_take_off_climbs_to_about_1_m_and_hovers() -> None:
    world = physics_world()
    assert world.state is DroneState.LANDED
    assert world.telemetry().altitude_m == pytest.approx(0.0, abs=0.02)
    world.takeoff()
    fly(world, Command.hover(), 1.0)
    assert world.state is DroneState.TAKING_OFF
    fly(world, Command.hover(), 5.0)
    assert world.state is DroneState.HOVERING
    assert world.telemetry().altitude_m == pytest.approx(1.0, abs=0.2)


def test_a_forward_command_moves_the_drone_forward_in_its_own_frame() -> None:
    # Facing north: forward is +y in the room.
    world = physics_world(start_pose=Pose(-2.0, -1.5, 1.0, math.pi / 2))
    start = world.pose
    fly(world, Command(pitch=0.5), 2.0)
    end = world.pose
    assert end.y_m - start.y_m > 0.5
    assert abs(end.x_m - start.x_m) < 0.05
    tel = world.telemetry()
    assert tel.vx_m_s > 0.3 and abs(tel.vy_m_s) < 0.05
    assert tel.pitch_rad > 0  # nose down, REP-103


def test_a_positive_roll_command_moves_the_drone_to_its_left() -> None:
    world = physics_world(start_pose=Pose(-2.0, 0.0, 1.0, 0.0))
    fly(world, Command(roll=0.5), 2.0)
    assert world.pose.y_m > 0.5
    assert world.telemetry().vy_m_s > 0.3


def test_a_positive_yaw_rate_turns_counter_clockwise() -> None:
    world = physics_world(start_pose=Pose(-2.0, 0.0, 1.0, 0.0))
    fly(world, Command(yaw_rate=0.5), 1.0)
    yaw = world.pose.yaw_rad
    # Half of 100 deg/s for 1 s, less the lag.
    assert math.radians(35) < yaw < math.radians(50)


def test_a_positive_vz_command_climbs_and_a_negative_one_descends() -> None:
    world = physics_world(start_pose=Pose(-2.0, 0.0, 1.0, 0.0))
    fly(world, Command(vz=1.0), 1.0)
    assert world.pose.z_m > 1.4
    assert world.telemetry().vz_m_s == pytest.approx(0.7, abs=0.05)
    fly(world, Command(vz=-1.0), 1.5)
    assert world.pose.z_m < 1.2


def test_a_zero_command_after_motion_holds_position_within_0_2_m_for_5_s() -> None:
    world = physics_world(start_pose=LANE_START)
    fly(world, Command(pitch=0.6, roll=0.2, yaw_rate=0.3, vz=0.3), 2.0)
    fly(world, Command.hover(), 1.5)  # brake
    settled = world.pose
    poses = fly(world, Command.hover(), 5.0)
    worst = max(math.dist((p.x_m, p.y_m, p.z_m), (settled.x_m, settled.y_m, settled.z_m))
                for p in poses)  # fmt: skip
    assert worst < 0.2
    assert world.state is DroneState.HOVERING


@pytest.mark.parametrize(
    ("max_speed_m_s", "command"),
    [(2.0, Command(pitch=1.0)), (1.0, Command(pitch=1.0)), (2.0, Command(pitch=1.0, roll=-1.0))],
)
def test_speed_saturates_below_the_configured_maximum(
    max_speed_m_s: float, command: Command
) -> None:
    air = dataclasses.replace(SimConfig().airframe, max_speed_m_s=max_speed_m_s)
    # Facing north-east, forward-right is east, along the lane.
    start = LANE_START if command.roll == 0 else Pose(-3.4, 1.5, 1.2, math.pi / 4)
    world = physics_world(start_pose=start, airframe=air)
    poses = fly(world, command, 4.0)
    speeds = [
        math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) / CONTROL_DT_S
        for a, b in itertools.pairwise(poses)
    ]
    assert world.state is DroneState.FLYING
    assert max(speeds) < max_speed_m_s
    assert speeds[-1] > 0.9 * max_speed_m_s  # it does get there


def test_a_command_that_is_not_refreshed_expires_and_the_drone_stops() -> None:
    world = physics_world(start_pose=LANE_START)
    world.send(Command(pitch=1.0))
    world.advance_to(world.time_s + 3.0)
    assert world.state is DroneState.HOVERING
    assert math.hypot(*world.velocity_m_s) < 0.1
    assert world.pose.x_m - LANE_START.x_m < 1.0


def test_land_descends_and_stops_the_motors() -> None:
    world = physics_world(start_pose=Pose(-2.0, 0.0, 1.0, 0.0))
    world.land()
    fly(world, Command(pitch=1.0), 1.0)  # sticks are ignored while landing
    assert world.state is DroneState.LANDING
    assert abs(world.pose.x_m + 2.0) < 0.05
    fly(world, Command.hover(), 5.0)
    assert world.state is DroneState.LANDED
    assert world.telemetry().altitude_m < 0.02


def test_commands_while_landed_do_not_move_the_drone() -> None:
    world = physics_world()
    start = world.pose
    fly(world, Command(pitch=1.0, roll=1.0, vz=1.0, yaw_rate=1.0), 2.0)
    assert world.state is DroneState.LANDED
    assert math.dist((start.x_m, start.y_m, start.z_m), (world.pose.x_m, world.pose.y_m,
                     world.pose.z_m)) < 1e-3  # fmt: skip
    assert world.pose.yaw_rad == pytest.approx(start.yaw_rad, abs=1e-6)


def test_a_flight_into_a_wall_crashes_and_reset_recovers() -> None:
    # Facing the south wall 1.5 m away, full forward.
    world = physics_world()
    world.reset(Pose(2.0, -1.5, 1.0, -math.pi / 2))
    fly(world, Command(pitch=1.0), 3.0)
    assert world.state is DroneState.CRASHED
    fly(world, Command.hover(), 2.0)
    assert world.pose.z_m < 0.3  # motors off: it fell
    crashed_at = world.pose
    fly(world, Command(pitch=1.0, vz=1.0), 1.0)  # commands while crashed do nothing
    assert math.dist((crashed_at.x_m, crashed_at.y_m), (world.pose.x_m, world.pose.y_m)) < 0.01
    with pytest.raises(CommandRejected):
        world.takeoff()
    world.reset()
    assert world.state is DroneState.LANDED
    pad = world.config.world.pad_m
    assert (world.pose.x_m, world.pose.y_m) == pytest.approx(pad)
    world.takeoff()
    fly(world, Command.hover(), 5.0)
    assert world.state is DroneState.HOVERING


def test_a_gentle_touch_of_a_wall_is_not_a_crash() -> None:
    world = physics_world(start_pose=Pose(2.0, -2.2, 1.0, -math.pi / 2))
    fly(world, Command(pitch=0.05), 6.0)  # about 0.17 m/s, into the wall 0.5 m away
    assert world.state is DroneState.FLYING
    assert world.pose.y_m < -2.6  # it reached the wall


def test_emergency_stops_the_motors_and_the_drone_falls() -> None:
    world = physics_world(start_pose=Pose(-2.0, 0.0, 1.5, 0.0))
    world.emergency()
    fly(world, Command.hover(), 1.5)
    assert world.state is DroneState.EMERGENCY
    assert world.pose.z_m < 0.2
    with pytest.raises(CommandRejected, match="emergency"):
        world.takeoff()


def test_the_battery_drains_with_flight_time() -> None:
    world = physics_world(start_pose=Pose(-2.0, 0.0, 1.0, 0.0))
    fly(world, Command.hover(), 36.0)  # 5 % of 12 minutes
    assert world.battery_pct == pytest.approx(95.0, abs=0.1)
    assert world.telemetry().battery_pct == world.battery_pct


def test_holding_full_climb_slows_under_the_ceiling_and_does_not_crash() -> None:
    world = physics_world(start_pose=Pose(-2.0, 1.5, 2.0, 0.0))
    fly(world, Command(vz=1.0), 4.0)
    assert world.state is DroneState.FLYING
    ceiling = world.config.world.size_m[2]
    assert world.pose.z_m + world.config.airframe.half_size_m[2] == pytest.approx(ceiling, abs=0.02)


def test_holding_full_descent_slows_near_the_floor_and_does_not_crash() -> None:
    world = physics_world(start_pose=Pose(-2.0, 1.5, 1.5, 0.0))
    poses = fly(world, Command(vz=-1.0), 5.0)
    speeds = [(b.z_m - a.z_m) / CONTROL_DT_S for a, b in itertools.pairwise(poses)]
    assert min(speeds) == pytest.approx(-0.7, abs=0.05)  # full speed high up
    assert world.state is DroneState.FLYING
    assert world.telemetry().altitude_m < 0.05  # it reached the floor, gently


def test_a_start_pose_inside_furniture_is_rejected_naming_it() -> None:
    world = physics_world()
    before = world.pose
    with pytest.raises(ValueError, match="inside 'cabinet'"):
        world.reset(Pose(2.5, 0.6, 0.5, 0.0))
    assert world.pose == before  # unchanged by the refusal
    assert world.state is DroneState.LANDED


def test_a_low_start_pose_lands_the_drone_on_whatever_is_below() -> None:
    world = physics_world()
    world.reset(Pose(0.3, -2.0, 0.0, 0.0))  # over the table, 0.75 m high
    assert world.state is DroneState.LANDED
    fly(world, Command.hover(), 0.5)
    assert world.pose.z_m == pytest.approx(0.75 + world.config.airframe.half_size_m[2], abs=0.02)
    assert world.telemetry().altitude_m < 0.02
    world.takeoff()
    fly(world, Command.hover(), 5.0)
    assert world.state is DroneState.HOVERING
    assert world.telemetry().altitude_m == pytest.approx(1.0, abs=0.2)
