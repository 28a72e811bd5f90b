"""The emulator's relative moves, flown on a toy point-mass drone (pure, no simulator)."""

from __future__ import annotations

import math

import pytest

from sketchpilot.command import Command
from sketchpilot.geometry import Pose, wrap_angle_rad
from sketchpilot.sim.emulate.tello.moves import MoveRequest, RelativeMove, parse_move


def step(pose: Pose, command: Command, dt_s: float = 0.02) -> Pose:
    """A drone whose body velocity is the command (1 m/s, 1 rad/s at full stick)."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    return Pose(
        pose.x_m + (c * command.pitch - s * command.roll) * dt_s,
        pose.y_m + (s * command.pitch + c * command.roll) * dt_s,
        pose.z_m + command.vz * dt_s,
        wrap_angle_rad(pose.yaw_rad + command.yaw_rate * dt_s),
    )


def fly(start: Pose, request: MoveRequest, steps: int = 2000) -> tuple[Pose, int]:
    move = RelativeMove(start, request, speed_fraction=1.0)
    pose = start
    for i in range(steps):
        command = move.update(pose)
        if command is None:
            return pose, i
        pose = step(pose, command)
    raise AssertionError(f"not there after {steps} steps: {pose} vs {move.goal}")


def test_moves_parse_to_body_frame_offsets_in_metres() -> None:
    assert parse_move("forward", ["50"]) == MoveRequest((0.5, 0.0, 0.0), 0.0)
    assert parse_move("right", ["120"]) == MoveRequest((0.0, -1.2, 0.0), 0.0)
    assert parse_move("down", ["20"]) == MoveRequest((0.0, 0.0, -0.2), 0.0)
    cw = parse_move("cw", ["90"])
    assert isinstance(cw, MoveRequest) and cw.turn_rad == pytest.approx(-math.pi / 2)


@pytest.mark.parametrize(
    ("verb", "args", "reply"),
    [
        ("forward", ["19"], "out of range"),
        ("back", ["501"], "out of range"),
        ("cw", ["0"], "out of range"),
        ("ccw", ["361"], "out of range"),
        ("up", [], "error"),
        ("up", ["a"], "error"),
        ("up", ["20", "30"], "error"),
    ],
)
def test_bad_moves_get_the_tellos_replies(verb: str, args: list[str], reply: str) -> None:
    assert parse_move(verb, args) == reply


def test_forward_goes_along_the_heading_and_stops_there() -> None:
    start = Pose(1.0, 2.0, 1.0, math.radians(90))  # facing +y
    end, _ = fly(start, MoveRequest((0.5, 0.0, 0.0), 0.0))
    assert (end.x_m, end.y_m, end.z_m) == pytest.approx((1.0, 2.5, 1.0), abs=0.06)


def test_left_and_up_use_flu_axes() -> None:
    start = Pose(0.0, 0.0, 1.0, 0.0)
    end, _ = fly(start, MoveRequest((0.0, 0.3, 0.4), 0.0))
    assert (end.x_m, end.y_m, end.z_m) == pytest.approx((0.0, 0.3, 1.4), abs=0.06)


def test_a_full_turn_goes_all_the_way_round() -> None:
    start = Pose(0.0, 0.0, 1.0, 0.3)
    end, steps = fly(start, MoveRequest((0.0, 0.0, 0.0), -2 * math.pi))
    assert wrap_angle_rad(end.yaw_rad - 0.3) == pytest.approx(0.0, abs=math.radians(4))
    assert steps * 0.02 > 2 * math.pi * 0.9  # it turned, at no more than 1 rad/s


def test_the_speed_setting_caps_horizontal_stick() -> None:
    move = RelativeMove(Pose(0.0, 0.0, 1.0, 0.0), MoveRequest((5.0, 0.0, 0.0), 0.0), 0.3)
    command = move.update(Pose(0.0, 0.0, 1.0, 0.0))
    assert command is not None and command.pitch == pytest.approx(0.3)
