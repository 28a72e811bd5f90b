from __future__ import annotations

import contextlib
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.drone.tello.state import (
    STANDARD_GRAVITY_M_S2,
    MissionPad,
    TelloState,
    TelloStateError,
    format_state,
    parse_state,
)
from sketchpilot.errors import MalformedPacket

# Real state datagrams, as quoted by clydemcqueen/tello_ros (state_socket.cpp) and a
# public tello-drone JavaScript library's tests (see the drone protocol notes, part B5).
SDK13 = (
    b"pitch:0;roll:-1;yaw:0;vgx:0;vgy:0;vgz:0;templ:46;temph:49;tof:10;h:0;bat:100;"
    b"baro:18.92;time:0;agx:-12.00;agy:16.00;agz:-993.00;\r\n"
)
SDK20 = (
    b"mid:-1;x:0;y:0;z:0;mpry:0,0,0;pitch:0;roll:5;yaw:0;vgx:0;vgy:0;vgz:0;templ:44;"
    b"temph:47;tof:10;h:0;bat:100;baro:17.84;time:0;agx:10.00;agy:-98.00;agz:-988.00;\r\n"
)
V010491 = (
    b"pitch:0;roll:0;yaw:0;vgx:0;vgy:0;vgz:0;templ:74;temph:76;tof:10;h:0;bat:81;"
    b"baro:70.96;time:0;agx:3.00;agy:-3.00;agz:-1000.00;"
)
MG = STANDARD_GRAVITY_M_S2 / 1000


def test_the_sdk_1_3_string_parses_to_its_values_in_si_units() -> None:
    state = parse_state(SDK13)
    assert state.pitch_rad == 0.0
    assert state.roll_rad == pytest.approx(math.radians(-1))
    assert state.templ_c == 46 and state.temph_c == 49
    assert state.tof_m == pytest.approx(0.10)
    assert state.height_m == 0.0
    assert state.battery_pct == 100.0
    assert state.baro_m == pytest.approx(18.92)
    assert state.motor_time_s == 0.0
    assert state.agx_m_s2 == pytest.approx(-12 * MG)
    assert state.agy_m_s2 == pytest.approx(16 * MG)
    assert state.agz_m_s2 == pytest.approx(-993 * MG)
    assert state.mission_pad is None
    assert state.extra == ()


def test_the_sdk_2_0_string_parses_its_mission_pad_fields_too() -> None:
    state = parse_state(SDK20)
    assert state.mission_pad == MissionPad(-1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert not state.mission_pad.detected
    assert state.roll_rad == pytest.approx(math.radians(5))
    assert state.baro_m == pytest.approx(17.84)
    assert state.agz_m_s2 == pytest.approx(-988 * MG)
    assert state.templ_c == 44 and state.temph_c == 47


def test_a_string_without_the_trailing_crlf_parses_the_same() -> None:
    state = parse_state(V010491)
    assert state.battery_pct == 81.0
    assert state.baro_m == pytest.approx(70.96)
    assert state.agz_m_s2 == pytest.approx(-1000 * MG)
    assert state.agz_m_s2 == pytest.approx(-STANDARD_GRAVITY_M_S2)


def test_moving_values_convert_from_wire_units() -> None:
    data = (
        b"mid:3;x:-45;y:120;z:80;mpry:1,-2,90;pitch:-7;roll:3;yaw:-170;vgx:12;vgy:-4;"
        b"vgz:-2;templ:60;temph:63;tof:152;h:140;bat:56;baro:101.25;time:42;"
        b"agx:-120.50;agy:30.00;agz:-990.00;\r\n"
    )
    state = parse_state(data)
    assert state.pitch_rad == pytest.approx(math.radians(-7))
    assert state.yaw_rad == pytest.approx(math.radians(-170))
    assert state.vgx_m_s == pytest.approx(1.2)
    assert state.vgy_m_s == pytest.approx(-0.4)
    assert state.vgz_m_s == pytest.approx(-0.2)
    assert state.height_m == pytest.approx(1.40)
    assert state.tof_m == pytest.approx(1.52)
    assert state.motor_time_s == 42.0
    pad = state.mission_pad
    assert pad is not None and pad.detected and pad.mid == 3
    assert (pad.x_m, pad.y_m, pad.z_m) == pytest.approx((-0.45, 1.20, 0.80))
    assert pad.yaw_rad == pytest.approx(math.radians(90))


def test_unknown_fields_are_kept_in_order() -> None:
    state = parse_state(V010491 + b"wifi:90;mode:x1;\r\n")
    assert state.extra == (("wifi", "90"), ("mode", "x1"))


def test_field_order_does_not_matter() -> None:
    fields = SDK13.strip().rstrip(b";").split(b";")
    shuffled = b";".join(reversed(fields)) + b";"
    assert parse_state(shuffled) == parse_state(SDK13)


@pytest.mark.parametrize(
    "data",
    [
        b"ok",
        b"",
        b"pitch:0;roll:0;yaw:0;h:0;",  # no battery level
        b"pitch:x;roll:0;yaw:0;h:0;bat:50;",
        b"pitch:0;roll:0;yaw:0;h:0;bat:150;",
        b"pitch:0;roll:0;yaw:0;h:0;bat:50;baro:nan;",
        b"pitch:0;roll:0;yaw:0;h:0;bat:50;baro:inf;",
        b"pitch:0;pitch:1;roll:0;yaw:0;h:0;bat:50;",
        b"pitch:0;roll:0;yaw:0;h:0;bat:50;mid:1;mpry:1,2;",
        b"pitch:0;roll;yaw:0;h:0;bat:50;",
        b"\xff\xfe\x00pitch:0",
        b"pitch:0;roll:0;yaw:0;h:0;bat:50;\x07",
        b"pitch:0;roll:0;yaw:0;h:0;bat:5",  # cut short
        b"pitch:0;" * 400,
    ],
)
def test_malformed_strings_raise_the_state_error(data: bytes) -> None:
    with pytest.raises(TelloStateError):
        parse_state(data)


def test_the_state_error_is_a_malformed_packet() -> None:
    assert issubclass(TelloStateError, MalformedPacket)


@given(st.binary(max_size=300))
def test_random_bytes_raise_only_the_state_error(data: bytes) -> None:
    with contextlib.suppress(TelloStateError):
        parse_state(data)


@given(st.integers(min_value=0, max_value=len(SDK20)))
def test_truncated_strings_parse_whole_or_raise_the_state_error(cut: int) -> None:
    try:
        state = parse_state(SDK20[:cut])
    except TelloStateError:
        return
    # Only a cut right after a ";" leaves a string with whole fields (fewer of them).
    assert SDK20[:cut].rstrip(b"\r\n").endswith(b";")
    assert state.battery_pct == 100.0
    assert state.roll_rad == parse_state(SDK20).roll_rad


@given(
    st.text(alphabet="pitchrolyawvgxzbt:;,.-0123456789 ", max_size=200),
)
def test_random_state_like_text_raises_only_the_state_error(text: str) -> None:
    with contextlib.suppress(TelloStateError):
        parse_state(text.encode("ascii"))


angles = st.integers(min_value=-180, max_value=180).map(lambda d: math.radians(d))


@given(
    pitch=angles,
    roll=angles,
    yaw=angles,
    h_cm=st.integers(min_value=-100, max_value=3000),
    bat=st.integers(min_value=0, max_value=100),
    vgx=st.integers(min_value=-100, max_value=100),
    agz=st.integers(min_value=-2000, max_value=2000),
)
def test_formatted_state_parses_back_to_the_same_values(
    pitch: float, roll: float, yaw: float, h_cm: int, bat: int, vgx: int, agz: int
) -> None:
    state = TelloState(
        pitch_rad=pitch,
        roll_rad=roll,
        yaw_rad=yaw,
        height_m=h_cm / 100,
        battery_pct=float(bat),
        vgx_m_s=vgx / 10,
        agz_m_s2=agz * MG,
        baro_m=12.5,
    )
    back = parse_state(format_state(state))
    assert back.pitch_rad == pytest.approx(pitch)
    assert back.roll_rad == pytest.approx(roll)
    assert back.yaw_rad == pytest.approx(yaw)
    assert back.height_m == pytest.approx(h_cm / 100)
    assert back.battery_pct == bat
    assert back.vgx_m_s == pytest.approx(vgx / 10)
    assert back.agz_m_s2 == pytest.approx(agz * MG)
    assert back.mission_pad is not None and back.mission_pad.mid == -2


def test_formatting_the_real_strings_gives_them_back_byte_for_byte() -> None:
    assert format_state(parse_state(SDK13), mission_pad_fields=False) == SDK13
    assert format_state(parse_state(SDK20)) == SDK20


def test_state_values_are_validated_on_construction() -> None:
    with pytest.raises(ValueError, match="finite"):
        TelloState(0.0, 0.0, math.nan, 0.0, 50.0)
    with pytest.raises(ValueError, match="battery_pct"):
        TelloState(0.0, 0.0, 0.0, 0.0, 101.0)
