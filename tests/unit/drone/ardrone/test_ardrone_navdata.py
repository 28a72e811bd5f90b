from __future__ import annotations

import contextlib
import math
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sketchpilot.drone.ardrone.navdata import (
    ArdroneState,
    CtrlState,
    Demo,
    NavdataError,
    NavdataOption,
    encode_navdata,
    parse_navdata,
    split_time_s,
)

# Real AR.Drone captures (provenance and expected values in their SOURCE.md) are read
# from the shared folder beside the project, not copied into it.
FIXTURES = Path(__file__).resolve().parents[4].parent / "shared" / "fixtures" / "ardrone"
if not FIXTURES.is_dir():
    pytest.skip(f"the AR.Drone captures are not at {FIXTURES}", allow_module_level=True)


def fixture_bytes(name: str) -> bytes:
    return (FIXTURES / name).read_bytes()


SET_BITS = {4, 6, 7, 23, 24, 25, 26, 27, 30}


def test_the_capture_header_decodes_to_its_sequence_and_state_bits(navdata_bin: bytes) -> None:
    nav = parse_navdata(navdata_bin)
    assert nav.sequence == 300711
    assert nav.vision_defined is True
    assert int(nav.state) == 0x4F8000D0
    for bit in range(32):
        assert bool(nav.state & (1 << bit)) == (bit in SET_BITS), bit
    assert ArdroneState.COM_WATCHDOG in nav.state
    assert ArdroneState.FLY not in nav.state
    assert ArdroneState.EMERGENCY not in nav.state
    assert nav.checksum == 46179


def test_the_capture_has_every_option_in_order_with_its_size(navdata_bin: bytes) -> None:
    nav = parse_navdata(navdata_bin)
    sizes = [148, 8, 52, 46, 16, 12, 88, 16, 24, 76, 56, 16, 44, 92, 108, 364, 328, 8, 40]
    sizes += [65, 12, 18, 75, 56, 72, 32, 8, 216]
    assert [o.tag for o in nav.options] == list(range(28))
    assert [o.size for o in nav.options] == sizes
    assert nav.options[27].name == "gps"
    for option in nav.options:
        option.fields()  # every option decodes by its layout


def test_the_demo_option_decodes_in_si_units(navdata_bin: bytes) -> None:
    demo = parse_navdata(navdata_bin).demo
    assert demo is not None
    assert demo.major is CtrlState.LANDED
    assert demo.ctrl_minor == 0
    assert demo.battery_pct == 50
    assert math.degrees(demo.theta_rad) == pytest.approx(2.974)
    assert math.degrees(demo.phi_rad) == pytest.approx(0.55)
    assert math.degrees(demo.psi_rad) == pytest.approx(1.933)
    assert demo.altitude_m == 0.0
    assert demo.vx_m_s * 1000 == pytest.approx(0.0585307739675045)
    assert demo.vy_m_s * 1000 == pytest.approx(-0.8817979097366333)
    assert demo.vz_m_s == 0.0
    assert demo.num_frames == 0
    assert demo.detection_camera_type == 3


def test_the_other_options_decode_to_the_values_upstream_asserts(navdata_bin: bytes) -> None:
    nav = parse_navdata(navdata_bin)

    def fields(tag: int) -> object:
        option = nav.option(tag)
        assert option is not None
        return option.fields()

    time = fields(1)
    assert split_time_s(time["time"]) * 1000 == pytest.approx(362979.125)  # type: ignore[index]
    raw = fields(2)
    assert raw["raw_accs"] == (2040, 2036, 2528)  # type: ignore[index]
    assert raw["raw_gyros"] == (-23, 15, 0)  # type: ignore[index]
    assert raw["vbat_raw"] == 11686  # type: ignore[index]
    assert raw["us_association_echo"] == 3758  # type: ignore[index]
    assert raw["us_courbe_temps"] == 21423  # type: ignore[index]
    assert raw["us_courbe_ref"] == 120  # type: ignore[index]
    assert raw["sum_echo"] == 3539193  # type: ignore[index]
    assert raw["alt_temp_raw"] == 243  # type: ignore[index]
    phys = fields(3)
    assert phys["accs_temp"] == pytest.approx(45.309303283691406)  # type: ignore[index]
    assert phys["gyro_temp"] == 55738  # type: ignore[index]
    assert phys["phys_accs"] == pytest.approx((80.2970962524414, -33.318603515625, -942.5283203125))  # type: ignore[index]
    assert fields(5)["theta_a"] == 4866  # type: ignore[index]
    assert fields(7)["euler_angles_trim_theta"] == pytest.approx(3028.916015625)  # type: ignore[index]
    assert fields(9)["sat_motor"] == (255, 255, 255, 255)  # type: ignore[index]
    altitude = fields(10)
    assert (altitude["altitude_vision"], altitude["altitude_raw"]) == (243, 243)  # type: ignore[index]
    vision = fields(13)
    assert vision["vision_state"] == 2  # type: ignore[index]
    assert vision["altitude_capture"] == 243  # type: ignore[index]
    assert split_time_s(vision["time_capture"]) * 1000 == pytest.approx(362.969)  # type: ignore[index, arg-type]
    assert vision["body_v"] == pytest.approx(
        (0.05845191329717636, -0.8817280530929565, 0.011505687609314919)
    )  # type: ignore[index]
    assert fields(17)["watchdog"] == 4822  # type: ignore[index]
    video = fields(19)
    assert (video["frame_size"], video["frame_number"]) == (4597, 46105)  # type: ignore[index]
    pressure = fields(21)
    assert [pressure[k] for k in ("up", "ut", "temperature", "pressure")] == [
        39148,
        32556,
        435,
        101586,
    ]  # type: ignore[index]
    magneto = fields(22)
    assert (magneto["mx"], magneto["my"], magneto["mz"]) == (30, -56, 80)  # type: ignore[index]
    assert magneto["heading_fusion_unwrapped"] == pytest.approx(1.933355689048767)  # type: ignore[index]
    assert magneto["magneto_radius"] == pytest.approx(387.31146240234375)  # type: ignore[index]
    assert fields(23)["state_x"][4] == pytest.approx(305.5962829589844)  # type: ignore[index]
    kalman = fields(24)
    assert kalman["offset_pressure"] == 101580  # type: ignore[index]
    assert kalman["cov_pwm"] == pytest.approx(0.6806257367134094)  # type: ignore[index]
    assert (kalman["effet_sol"], kalman["rejet_us"]) == (1, 0)  # type: ignore[index]
    assert fields(26)["link_quality"] == 0  # type: ignore[index]
    gps = fields(27)
    assert (gps["latitude"], gps["longitude"], gps["elevation"]) == (
        34.0905016,
        -118.2766877,
        122.64,
    )  # type: ignore[index]
    assert (gps["lat_fuse"], gps["lon_fuse"]) == (34.0904833, -118.2766982)  # type: ignore[index]
    assert gps["data_available"] == 7  # type: ignore[index]
    assert gps["speed"] == pytest.approx(0.1)  # type: ignore[index]
    assert split_time_s(gps["last_frame_timestamp"]) == pytest.approx(2.409591)  # type: ignore[index, arg-type]
    assert gps["nb_satellites"] == 9  # type: ignore[index]
    assert gps["channels"][:4] == (10, 26, 5, 21)  # type: ignore[index]
    assert gps["channels"][-2:] == (138, 0)  # type: ignore[index]
    assert (gps["gps_plugged"], gps["ephemeris_status"], gps["firmware_status"]) == (1, 73, 1)  # type: ignore[index]


def test_a_changed_byte_inside_the_demo_option_is_a_checksum_mismatch(navdata_bin: bytes) -> None:
    data = bytearray(navdata_bin)
    data[23] = (data[23] + 1) % 256
    with pytest.raises(NavdataError, match="checksum"):
        parse_navdata(bytes(data))


def test_a_capture_without_its_checksum_option_reads_beyond_the_end(navdata_bin: bytes) -> None:
    with pytest.raises(NavdataError, match="beyond the end"):
        parse_navdata(navdata_bin[:-8])


def test_a_four_byte_buffer_is_not_a_header() -> None:
    with pytest.raises(NavdataError):
        parse_navdata(bytes([1, 2, 3, 4]))


def test_the_bootstrap_packet_captured_on_a_real_drone_parses() -> None:
    packet = bytes.fromhex("88776655 100c804f 01000000 00000000 ffff0800 a6020000")
    nav = parse_navdata(packet)
    assert nav.bootstrap
    assert ArdroneState.NAVDATA_DEMO in nav.state
    assert nav.sequence == 1
    assert nav.options == ()
    assert nav.demo is None
    assert nav.checksum == 678


def _synthetic_vector() -> bytes:
    # turboshrimp navdata_test.clj: demo + vision_detect, checksum 4104.
    header = struct.pack("<IIII", 0x55667788, 0x0F8004D0, 870, 0)
    demo = struct.pack("<HHII3fi3fI", 0, 148, 0x20000, 100, -1075.0, -2904.0, -215.0, 0, 0, 0, 0, 0)
    demo += bytes(48) + struct.pack("<II", 0, 4) + bytes(48)
    detect = struct.pack("<HHI", 16, 328, 2)
    for _ in range(6):
        detect += struct.pack("<4I", 1, 2, 3, 4)
    detect += struct.pack("<4f", *[-1075.0] * 4) + bytes(4 * 36 + 4 * 12)
    detect += struct.pack("<4I", 1, 2, 2, 2)
    return header + demo + detect + bytes.fromhex("ffff0800 08100000")


def test_the_synthetic_demo_vector_decodes_to_the_asserted_values() -> None:
    nav = parse_navdata(_synthetic_vector())
    assert nav.checksum == 4104
    assert nav.state == ArdroneState(260048080)
    assert ArdroneState.NAVDATA_DEMO in nav.state and not nav.bootstrap
    demo = nav.demo
    assert demo is not None
    assert demo.major is CtrlState.LANDED and demo.battery_pct == 100
    assert math.degrees(demo.theta_rad) == pytest.approx(-1.075)
    assert math.degrees(demo.phi_rad) == pytest.approx(-2.904)
    assert math.degrees(demo.psi_rad) == pytest.approx(-0.215)
    assert demo.detection_camera_type == 4
    detect = nav.option(16)
    assert detect is not None
    f = detect.fields()
    assert f["nb_detected"] == 2
    assert f["type"] == (1, 2, 3, 4)
    assert f["camera_source"] == (1, 2, 2, 2)


def test_unknown_options_are_kept_as_bytes_and_skipped_by_size() -> None:
    demo = Demo(2, 0, 80, 0.1, -0.2, 0.3, 1.25, 0.5, -0.25, 0.0)
    packet = encode_navdata(
        ArdroneState.NAVDATA_DEMO, 9, demo=demo, options=[NavdataOption(999, b"\x01\x02\x03")]
    )
    nav = parse_navdata(packet)
    assert nav.option(999) == NavdataOption(999, b"\x01\x02\x03")
    assert nav.options[1].name == "unknown_999"
    with pytest.raises(NavdataError):
        nav.options[1].fields()
    assert nav.demo is not None
    assert nav.demo.altitude_m == 1.25
    assert nav.demo.theta_rad == pytest.approx(0.1, abs=1e-6)


def test_an_option_smaller_than_its_header_is_refused() -> None:
    body = struct.pack("<IIII", 0x55667788, 0, 1, 0) + struct.pack("<HH", 5, 2)
    packet = body + struct.pack("<HHI", 0xFFFF, 8, sum(body))
    with pytest.raises(NavdataError, match="size 2"):
        parse_navdata(packet)


def test_a_bad_magic_is_refused(navdata_bin: bytes) -> None:
    with pytest.raises(NavdataError, match="magic"):
        parse_navdata(b"\0\0\0\0" + navdata_bin[4:])


demo_strategy = st.builds(
    Demo,
    ctrl_state=st.integers(0, 9),
    ctrl_minor=st.integers(0, 13),
    battery_pct=st.integers(0, 100),
    theta_rad=st.floats(-1, 1),
    phi_rad=st.floats(-1, 1),
    psi_rad=st.floats(-3.2, 3.2),
    altitude_m=st.floats(0, 10),
    vx_m_s=st.floats(-5, 5),
    vy_m_s=st.floats(-5, 5),
    vz_m_s=st.floats(-5, 5),
    num_frames=st.integers(0, 2**32 - 1),
)


@settings(deadline=None)  # no time limit: CI machines are shared
@given(demo_strategy, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1))
def test_encode_then_parse_round_trips_the_demo_option(demo: Demo, state: int, seq: int) -> None:
    nav = parse_navdata(encode_navdata(ArdroneState(state), seq, demo=demo))
    assert nav.sequence == seq and int(nav.state) == state
    assert nav.demo is not None
    got = nav.demo
    assert (got.ctrl_state, got.ctrl_minor, got.battery_pct, got.num_frames) == (
        demo.ctrl_state,
        demo.ctrl_minor,
        demo.battery_pct,
        demo.num_frames,
    )
    assert got.altitude_m == pytest.approx(demo.altitude_m, abs=0.0006)
    for name in ("theta_rad", "phi_rad", "psi_rad", "vx_m_s", "vy_m_s", "vz_m_s"):
        assert getattr(got, name) == pytest.approx(getattr(demo, name), rel=1e-6, abs=1e-6)


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.binary(max_size=5000))
def test_random_bytes_raise_only_navdata_error(data: bytes) -> None:
    with contextlib.suppress(NavdataError):
        parse_navdata(data)


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.integers(0, 2119))
def test_every_truncation_of_the_capture_raises_navdata_error(length: int) -> None:
    with pytest.raises(NavdataError):
        parse_navdata(fixture_bytes("navdata.bin")[:length])


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.integers(0, 2119), st.integers(1, 255))
def test_every_corrupted_byte_of_the_capture_is_detected(index: int, delta: int) -> None:
    data = bytearray(fixture_bytes("navdata.bin"))
    data[index] = (data[index] + delta) % 256
    try:
        nav = parse_navdata(bytes(data))
    except NavdataError:
        return
    # A single changed byte always changes the byte sum, except in the magic, where
    # 0x89 is the accepted alternate first byte.
    assert index == 0 and nav.sequence == 300711


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.binary(min_size=0, max_size=400), st.integers(0, 40))
def test_corrupted_options_in_a_valid_frame_raise_only_navdata_error(
    garbage: bytes, tag: int
) -> None:
    packet = encode_navdata(ArdroneState(0), 1, options=[NavdataOption(tag, garbage)])
    try:
        nav = parse_navdata(packet)
    except NavdataError:
        assert tag == 0  # a demo option too short for its layout
        return
    for option in nav.options:
        with contextlib.suppress(NavdataError):
            option.fields()


def test_options_built_from_fields_decode_to_the_same_fields() -> None:
    option = NavdataOption.from_fields(22, {"mx": 30, "my": -56, "magneto_raw": (1.0, 2.0, 3.0)})
    assert option.size == 75
    fields = option.fields()
    assert (fields["mx"], fields["my"], fields["magneto_raw"]) == (30, -56, (1.0, 2.0, 3.0))
    assert fields["magneto_state"] == 0
    assert NavdataOption.from_fields(27, gps=True).size == 216
    with pytest.raises(ValueError, match="no fields"):
        NavdataOption.from_fields(1, {"nonsense": 1})
    with pytest.raises(ValueError, match="takes 3 values"):
        NavdataOption.from_fields(4, {"offset_g": (1.0,)})
    with pytest.raises(ValueError):
        NavdataOption.from_fields(17, {"watchdog": -1})  # a u32
    with pytest.raises(ValueError, match="no known layout"):
        NavdataOption.from_fields(99)


def test_the_capture_rebuilt_from_its_decoded_fields_is_byte_identical(navdata_bin: bytes) -> None:
    nav = parse_navdata(navdata_bin)
    rebuilt = [
        NavdataOption.from_fields(o.tag, dict(o.fields().items), gps=o.tag == 27)
        for o in nav.options
    ]
    packet = encode_navdata(nav.state, nav.sequence, options=rebuilt, vision_defined=True)
    assert packet == navdata_bin
