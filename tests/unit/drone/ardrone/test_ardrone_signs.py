from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.ardrone.at import Pcmd, encode
from sketchpilot.drone.ardrone.navdata import ArdroneState, CtrlState, Demo
from sketchpilot.drone.ardrone.signs import (
    command_to_pcmd,
    demo_from_telemetry,
    drone_state,
    pcmd_to_command,
    telemetry_from_demo,
)


@pytest.mark.parametrize(
    ("command", "pcmd"),
    [
        (Command(pitch=0.5), Pcmd(1, 0.0, -0.5, 0.0, 0.0)),  # forward is nose down
        (Command(roll=0.5), Pcmd(1, -0.5, 0.0, 0.0, 0.0)),  # left is negative roll
        (Command(vz=0.5), Pcmd(1, 0.0, 0.0, 0.5, 0.0)),  # up is positive gaz
        (Command(yaw_rate=0.5), Pcmd(1, 0.0, 0.0, 0.0, -0.5)),  # counter-clockwise
        (Command.hover(), Pcmd(0, 0.0, 0.0, 0.0, 0.0)),  # hover flag, not "level"
    ],
)
def test_each_axis_maps_to_the_drone_sign(command: Command, pcmd: Pcmd) -> None:
    assert command_to_pcmd(command) == pcmd
    assert pcmd_to_command(pcmd) == command


def test_the_zero_command_never_sends_negative_zero() -> None:
    line = encode(command_to_pcmd(Command(pitch=0.25)), 1)
    assert b"-2147483648" not in line
    assert line == b"AT*PCMD=1,1,0,-1098907648,0,0\r"


def test_a_pcmd_without_the_progressive_flag_is_hover_whatever_its_axes() -> None:
    assert pcmd_to_command(Pcmd(0, 0.5, 0.5, 0.5, 0.5)) == Command.hover()


@settings(deadline=None)  # no time limit: CI machines are shared
@given(*[st.floats(-1, 1)] * 4)
def test_command_to_pcmd_and_back_is_the_identity(r: float, p: float, z: float, y: float) -> None:
    command = Command(r, p, z, y)
    assert pcmd_to_command(command_to_pcmd(command)) == Command(*(v + 0.0 for v in (r, p, z, y)))


def test_telemetry_signs_follow_rep_103() -> None:
    demo = Demo(
        ctrl_state=CtrlState.FLYING,
        ctrl_minor=0,
        battery_pct=64,
        theta_rad=-0.1,  # nose down
        phi_rad=0.05,  # right wing down
        psi_rad=0.3,  # clockwise
        altitude_m=1.5,
        vx_m_s=0.4,
        vy_m_s=0.2,  # to the right
        vz_m_s=-0.1,  # upwards
    )
    t = telemetry_from_demo(demo, ArdroneState.FLY, 12.0)
    assert t.state is DroneState.FLYING and t.time_s == 12.0 and t.battery_pct == 64.0
    assert (t.pitch_rad, t.roll_rad, t.yaw_rad) == (0.1, 0.05, -0.3)
    assert (t.vx_m_s, t.vy_m_s, t.vz_m_s) == (0.4, -0.2, 0.1)
    assert t.altitude_m == 1.5
    back = demo_from_telemetry(t)
    assert (back.theta_rad, back.phi_rad, back.psi_rad) == (-0.1, 0.05, 0.3)
    assert (back.vy_m_s, back.vz_m_s) == (0.2, -0.1)


@pytest.mark.parametrize(
    ("bits", "major", "expected"),
    [
        (ArdroneState.EMERGENCY, CtrlState.FLYING, DroneState.EMERGENCY),
        (ArdroneState(0), CtrlState.LANDED, DroneState.LANDED),
        (ArdroneState.FLY, CtrlState.TRANS_TAKEOFF, DroneState.TAKING_OFF),
        (ArdroneState.FLY, CtrlState.HOVERING, DroneState.HOVERING),
        (ArdroneState.FLY, CtrlState.TRANS_LANDING, DroneState.LANDING),
        (ArdroneState.FLY, None, DroneState.FLYING),  # bootstrap: no demo option
        (ArdroneState(0), None, DroneState.LANDED),
    ],
)
def test_the_drone_state_comes_from_the_ctrl_state_and_the_emergency_bit(
    bits: ArdroneState, major: CtrlState | None, expected: DroneState
) -> None:
    demo = None if major is None else Demo(int(major), 0, 50, 0, 0, 0, 0, 0, 0, 0)
    assert drone_state(bits, demo) is expected


def test_an_unknown_major_state_from_newer_firmware_is_read_from_the_fly_bit() -> None:
    demo = Demo(42, 0, 50, 0, 0, 0, 0, 0, 0, 0)
    assert demo.major is None
    assert drone_state(ArdroneState.FLY, demo) is DroneState.FLYING


def test_a_crash_is_reported_as_landed_with_the_emergency_bit() -> None:
    demo = demo_from_telemetry(Telemetry(0.0, DroneState.CRASHED, 30.0, 0.0))
    assert demo.major is CtrlState.LANDED
    assert math.isclose(demo.battery_pct, 30)
