"""The Command -> rc mapping and the state -> Telemetry mapping, and their inverses in the
emulator: signs checked one axis at a time."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.tello.mapping import TelloConfig, rc_from_command, telemetry_from_state
from sketchpilot.drone.tello.state import STANDARD_GRAVITY_M_S2, format_state, parse_state
from sketchpilot.sim.emulate.tello import state_from_telemetry


def test_forward_is_rc_b_positive() -> None:
    assert rc_from_command(Command(pitch=0.5)) == (0, 50, 0, 0)


def test_left_is_rc_a_negative_because_rc_a_is_right_positive() -> None:
    assert rc_from_command(Command(roll=0.25)) == (-25, 0, 0, 0)


def test_climb_is_rc_c_positive() -> None:
    assert rc_from_command(Command(vz=-1.0)) == (0, 0, -100, 0)


def test_counter_clockwise_is_rc_d_negative_because_rc_d_is_clockwise_positive() -> None:
    assert rc_from_command(Command(yaw_rate=0.4)) == (0, 0, 0, -40)


def test_max_rc_pct_scales_every_axis() -> None:
    assert rc_from_command(Command(1.0, -1.0, 0.5, -0.5), max_rc_pct=40) == (-40, -40, 20, 20)


@given(st.tuples(*[st.floats(min_value=-1, max_value=1)] * 4), st.integers(1, 100))
def test_rc_values_are_always_integers_in_range(
    axes: tuple[float, float, float, float], max_rc_pct: int
) -> None:
    values = rc_from_command(Command(*axes), max_rc_pct)
    assert all(isinstance(v, int) and -max_rc_pct <= v <= max_rc_pct for v in values)


def test_state_maps_to_flu_telemetry() -> None:
    # Tello FRD: nose up 10 deg, right wing down 5 deg, turned 30 deg clockwise, moving
    # forward 1 m/s, right 0.5 m/s, down 0.2 m/s.
    data = (
        b"pitch:10;roll:5;yaw:30;vgx:10;vgy:5;vgz:2;templ:60;temph:62;tof:130;h:120;"
        b"bat:77;baro:10.00;time:3;agx:0.00;agy:0.00;agz:-1000.00;\r\n"
    )
    telemetry = telemetry_from_state(parse_state(data), DroneState.FLYING, 4.0)
    assert telemetry.time_s == 4.0 and telemetry.state is DroneState.FLYING
    assert telemetry.battery_pct == 77.0
    assert telemetry.altitude_m == pytest.approx(1.2)
    assert telemetry.pitch_rad == pytest.approx(math.radians(-10))  # FLU: nose down +
    assert telemetry.roll_rad == pytest.approx(math.radians(5))
    assert telemetry.yaw_rad == pytest.approx(math.radians(-30))  # FLU: ccw +
    assert telemetry.vx_m_s == pytest.approx(1.0)
    assert telemetry.vy_m_s == pytest.approx(-0.5)  # FLU: left +
    assert telemetry.vz_m_s == pytest.approx(-0.2)  # FLU: up +


angle = st.floats(min_value=-0.7, max_value=0.7)
speed = st.floats(min_value=-3, max_value=3)


@given(angle, angle, st.floats(min_value=-3.1, max_value=3.1), speed, speed, speed)
def test_the_emulators_state_reads_back_as_the_simulators_telemetry(
    roll: float, pitch: float, yaw: float, vx: float, vy: float, vz: float
) -> None:
    sim = Telemetry(
        time_s=1.0,
        state=DroneState.FLYING,
        battery_pct=66.0,
        altitude_m=1.5,
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=yaw,
        vx_m_s=vx,
        vy_m_s=vy,
        vz_m_s=vz,
    )
    wire = format_state(state_from_telemetry(sim, None, motor_time_s=12.0))
    back = telemetry_from_state(parse_state(wire), DroneState.FLYING, 1.0)
    half_degree = math.radians(0.5) + 1e-9
    assert back.roll_rad == pytest.approx(roll, abs=half_degree)
    assert back.pitch_rad == pytest.approx(pitch, abs=half_degree)
    assert math.remainder(back.yaw_rad - yaw, 2 * math.pi) == pytest.approx(0, abs=half_degree)
    for got, want in ((back.vx_m_s, vx), (back.vy_m_s, vy), (back.vz_m_s, vz)):
        assert got == pytest.approx(want, abs=0.05 + 1e-9)  # dm/s on the wire
    assert back.altitude_m == pytest.approx(1.5)
    assert back.battery_pct == 66.0


def test_a_level_drone_at_rest_reads_minus_one_g_on_its_z_axis() -> None:
    sim = Telemetry(time_s=0.0, state=DroneState.HOVERING, battery_pct=90.0, altitude_m=1.0)
    state = state_from_telemetry(sim, None, 0.0)
    assert state.agz_m_s2 == pytest.approx(-STANDARD_GRAVITY_M_S2)
    nose_up = Telemetry(
        time_s=0.0, state=DroneState.FLYING, battery_pct=90.0, altitude_m=1.0, pitch_rad=-0.2
    )
    assert state_from_telemetry(nose_up, None, 0.0).agx_m_s2 > 0  # FRD: sin(pitch) g


def test_on_the_ground_the_state_says_h_0_and_tof_10_cm() -> None:
    landed = Telemetry(time_s=0.0, state=DroneState.LANDED, battery_pct=90.0, altitude_m=0.04)
    state = parse_state(format_state(state_from_telemetry(landed, None, 0.0)))
    assert state.height_m == 0.0
    assert state.tof_m == pytest.approx(0.1)


@pytest.mark.parametrize(
    "kwargs", [{"max_rc_pct": 0}, {"max_rc_pct": 101}, {"max_rc_pct": 50.5}, {"hfov_deg": 0.0}]
)
def test_bad_tello_config_is_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        TelloConfig(**kwargs)  # type: ignore[arg-type]
