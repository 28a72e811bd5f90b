"""The pure pieces: codec, RTP, command mapping, URLs; hypothesis on every parser."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sketchpilot.command import Command
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.link import LinkUrl, parse_url
from sketchpilot.drone.mavlink.mapping import (
    BodyVelocity,
    VelocityLimits,
    body_velocity_to_command,
    command_to_body_velocity,
    heading_from_yaw,
    ned_to_body_flu,
    yaw_from_heading,
)
from sketchpilot.drone.mavlink.rtp import RtpDepacketizer, RtpPacketizer
from sketchpilot.drone.mavlink.session import MavlinkSession
from sketchpilot.drone.mavlink.wire import MAV, Flavour
from sketchpilot.sim.emulate.mavlink.intent import VehicleConfig
from sketchpilot.sim.emulate.mavlink.vehicle import MavlinkVehicle

fraction = st.floats(-1.0, 1.0, allow_nan=False)


def heartbeat(system: int = 1) -> bytes:
    msg = MAV.MAVLink_heartbeat_message(2, wire.MAV_AUTOPILOT_PX4, 1, wire.PX4_HOLD, 3, 3)
    return wire.MavlinkCodec(system, 1).encode(msg)


def test_px4_custom_modes_are_main_and_sub_mode_bytes() -> None:
    assert wire.PX4_HOLD == 50593792 and wire.PX4_OFFBOARD == 393216
    assert wire.px4_mode_of(wire.PX4_LAND) == (4, 6)
    assert wire.mode_name(Flavour.PX4, wire.PX4_TAKEOFF) == "AUTO.TAKEOFF"
    assert wire.mode_name(Flavour.ARDUPILOT, 4) == "GUIDED"
    assert Flavour.from_autopilot(12) is Flavour.PX4
    assert Flavour.from_autopilot(3) is Flavour.ARDUPILOT
    assert Flavour.from_autopilot(8) is None


def test_the_codec_decodes_every_frame_of_a_datagram_and_counts_a_truncated_one() -> None:
    codec = wire.MavlinkCodec(255, 190)
    decoded = codec.decode(heartbeat() + heartbeat())
    assert [m.get_type() for m in decoded.messages] == ["HEARTBEAT", "HEARTBEAT"]
    assert decoded.bad_frames == 0
    cut = codec.decode(heartbeat() + heartbeat()[:-3])
    assert len(cut.messages) == 1 and cut.bad_frames == 1
    # The cut frame spoils nothing after it.
    assert len(codec.decode(heartbeat()).messages) == 1


@given(st.binary(max_size=400))
@settings(max_examples=100, deadline=None)
def test_no_datagram_makes_the_codec_the_session_or_the_vehicle_raise(data: bytes) -> None:
    wire.MavlinkCodec(255, 190).decode(data)
    session = MavlinkSession(0.0)
    session.receive(heartbeat(), 0.0)
    session.receive(data, 0.1)
    session.poll(0.2)
    MavlinkVehicle(VehicleConfig(), 0.0).receive(data, 0.0)


@given(st.binary(max_size=300), st.integers(0, 299))
@settings(max_examples=100, deadline=None)
def test_a_flipped_byte_in_a_frame_is_dropped_or_decoded_never_raised(
    payload: bytes, position: int
) -> None:
    text = payload[:50].decode("latin-1").encode("ascii", "replace")
    frame = bytearray(wire.MavlinkCodec(1, 1).encode(MAV.MAVLink_statustext_message(4, text)))
    frame[position % len(frame)] ^= 0x5A
    decoded = wire.MavlinkCodec(255, 190).decode(bytes(frame))
    assert len(decoded.messages) + decoded.bad_frames >= 1


@given(st.lists(st.binary(min_size=1, max_size=3000), min_size=1, max_size=6))
@settings(max_examples=100, deadline=None)
def test_rtp_packets_rebuild_the_same_access_unit(nals: list[bytes]) -> None:
    # Annex-B escapes: no 00 00 0x inside a NAL unit, first byte a valid header.
    units = [bytes([0x41]) + n.replace(b"\0", b"\1") for n in nals]
    access_unit = b"".join(b"\0\0\0\1" + u for u in units)
    packets = RtpPacketizer(mtu_bytes=500).packetize(access_unit, 1.5)
    assert all(len(p) <= 500 for p in packets)
    depacketizer = RtpDepacketizer()
    out = [a for p in packets for a in depacketizer.feed(p)]
    assert [a.payload for a in out] == [access_unit]
    assert out[0].timestamp == 135000


def test_a_picture_with_a_lost_packet_is_dropped_and_the_next_one_comes_through() -> None:
    packetizer = RtpPacketizer(mtu_bytes=200)
    first = packetizer.packetize(b"\0\0\0\1\x65" + b"\1" * 1000, 0.0)
    second = packetizer.packetize(b"\0\0\0\1\x41" + b"\2" * 100, 0.033)
    depacketizer = RtpDepacketizer()
    out = [a for p in first[:2] + first[3:] + second for a in depacketizer.feed(p)]
    assert [a.payload[4] for a in out] == [0x41]
    assert depacketizer.lost_pictures == 1


@given(st.lists(st.binary(max_size=100), max_size=20))
def test_no_packet_makes_the_depacketizer_raise(packets: list[bytes]) -> None:
    depacketizer = RtpDepacketizer()
    for packet in packets:
        depacketizer.feed(b"\x80\x60" + packet)
        depacketizer.feed(packet)


@given(fraction, fraction, fraction, fraction)
def test_commands_map_to_body_velocities_with_mavlinks_signs_and_back(
    roll: float, pitch: float, vz: float, yaw_rate: float
) -> None:
    limits = VelocityLimits(horizontal_m_s=2.0, vertical_m_s=0.5, yaw_rate_rad_s=1.0)
    command = Command(roll, pitch, vz, yaw_rate)
    v = command_to_body_velocity(command, limits)
    assert math.isclose(v.forward_m_s, 2.0 * pitch) and math.isclose(v.right_m_s, -2.0 * roll)
    assert math.isclose(v.down_m_s, -0.5 * vz) and math.isclose(v.yaw_rate_rad_s, -yaw_rate)
    back = body_velocity_to_command(v, limits)
    assert all(
        math.isclose(a, b, abs_tol=1e-12)
        for a, b in zip(back.as_tuple(), command.as_tuple(), strict=True)
    )


def test_a_full_forward_command_asks_for_the_configured_speed() -> None:
    v = command_to_body_velocity(Command(pitch=1.0, vz=1.0), VelocityLimits())
    assert v == BodyVelocity(forward_m_s=1.0, down_m_s=-0.7)
    with pytest.raises(ValueError, match="horizontal_m_s"):
        VelocityLimits(horizontal_m_s=0.0)


@given(st.floats(-math.pi, math.pi))
def test_heading_and_yaw_are_inverse_and_north_is_a_quarter_turn_left_of_east(
    yaw: float,
) -> None:
    assert math.isclose(
        math.remainder(yaw_from_heading(heading_from_yaw(yaw)) - yaw, 2 * math.pi),
        0.0,
        abs_tol=1e-9,
    )
    assert math.isclose(heading_from_yaw(math.pi / 2), 0.0, abs_tol=1e-12)
    forward, left, up = ned_to_body_flu(1.0, 0.0, 0.5, heading_rad=math.pi / 2)
    assert (round(forward, 9), round(left, 9), up) == (0.0, 1.0, -0.5)


def test_urls_listen_or_send_and_bad_ones_say_what_to_type() -> None:
    assert parse_url("udpin://0.0.0.0:14540") == LinkUrl(True, "0.0.0.0", 14540)
    assert parse_url("udpout://127.0.0.1:14580") == LinkUrl(False, "127.0.0.1", 14580)
    for bad in ("tcp://1.2.3.4:5760", "udpin://:14540", "udpin://0.0.0.0:0", "udpin://x y:1"):
        with pytest.raises(ValueError, match="MAVLink URL"):
            parse_url(bad)


any_float = st.floats(allow_nan=True, allow_infinity=True, width=32)


@given(
    st.lists(
        st.tuples(st.sampled_from(["attitude", "local", "global", "battery", "landed"]),
                  any_float, any_float, st.integers(-2**31, 2**31 - 1)),
        max_size=30,
    )
)  # fmt: skip
@settings(max_examples=100, deadline=None)
def test_any_telemetry_values_from_the_vehicle_give_valid_telemetry(
    messages: list[tuple[str, float, float, int]],
) -> None:
    codec = wire.MavlinkCodec(1, 1)
    session = MavlinkSession(0.0)
    session.receive(heartbeat(), 0.0)
    for kind, a, b, n in messages:
        msg = _telemetry_message(kind, a, b, n)
        session.receive(codec.encode(msg), 0.1)
        telemetry = session.telemetry(0.1)  # validated on construction: finite, in range
        assert 0.0 <= telemetry.battery_pct <= 100.0 and telemetry.altitude_m >= 0.0


def _telemetry_message(kind: str, a: float, b: float, n: int) -> object:
    if kind == "attitude":
        return MAV.MAVLink_attitude_message(0, a, b, a, 0, 0, b)
    if kind == "local":
        return MAV.MAVLink_local_position_ned_message(0, 0, 0, 0, a, b, a)
    if kind == "global":
        return MAV.MAVLink_global_position_int_message(0, 0, 0, 0, n, 0, 0, 0, 0)
    if kind == "battery":
        remaining = max(-128, min(127, n))
        return MAV.MAVLink_sys_status_message(0, 0, 0, 0, 0, -1, remaining, 0, 0, 0, 0, 0, 0)
    return MAV.MAVLink_extended_sys_state_message(0, n & 0xFF)
