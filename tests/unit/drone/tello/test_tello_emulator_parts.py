"""The Tello emulator's pure parts: its configuration, command line and video framing."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from sketchpilot.drone.tello.video import NAL_PPS, NAL_SPS, H264Encoder, nal_type, nal_units
from sketchpilot.errors import UsageError
from sketchpilot.sim.emulate import tello as emulate_tello
from sketchpilot.sim.emulate.tello import TelloEmulatorConfig, split_parameter_sets


def test_the_port_base_keeps_the_sdks_spacing() -> None:
    config = TelloEmulatorConfig.from_port_base(20000)
    assert (config.command_port, config.state_port, config.video_port) == (20000, 20001, 22222)
    default = TelloEmulatorConfig()
    assert (default.command_port, default.state_port, default.video_port) == (8889, 8890, 11111)


@pytest.mark.parametrize("base", [0, -1, 64000, 70000])
def test_a_port_base_that_does_not_fit_is_rejected(base: int) -> None:
    with pytest.raises(ValueError, match="port"):
        TelloEmulatorConfig.from_port_base(base)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"auto_land_s": 0.0},
        {"auto_land_s": float("inf")},
        {"state_rate_hz": -10.0},
        {"state_port": 0},
        {"video_port": 65536},
        {"command_port": True},
        {"video_gop_frames": 0},
    ],
)
def test_bad_emulator_settings_are_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        TelloEmulatorConfig(**kwargs)  # type: ignore[arg-type]


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="sketchpilot emulate")
    emulate_tello.register_emulator(parser.add_subparsers(dest="drone"))
    return parser.parse_args(argv)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["tello", "--port-base", "70000"], "port base"),
        (["tello", "--auto-land", "0"], "auto_land_s"),
        (["tello", "--sim-seed", "-3"], "--sim-seed"),
    ],
)
def test_the_command_line_refuses_bad_values_with_a_usage_error(
    argv: list[str], message: str
) -> None:
    args = parse(argv)
    with pytest.raises(UsageError, match=message):
        args.func(args)


def test_the_command_line_defaults_are_the_tellos_ports_on_loopback() -> None:
    args = parse(["tello"])
    assert (args.host, args.port_base, args.auto_land) == ("127.0.0.1", 8889, 15.0)


def test_keyframes_send_sps_and_pps_as_pieces_of_their_own() -> None:
    encoder = H264Encoder(64, 48, gop_frames=2)
    image = np.zeros((48, 64, 3), np.uint8)
    key = encoder.encode(image)
    pieces = split_parameter_sets(key)
    assert [nal_type(p) for p in pieces[:2]] == [NAL_SPS, NAL_PPS]
    assert len(pieces) == 3 and b"".join(pieces) == key
    assert len(pieces[0]) < 40 and len(pieces[1]) < 20  # a Tello sends 13 and 8 bytes
    delta = encoder.encode(image)
    assert split_parameter_sets(delta) == [delta]


def test_nal_units_split_at_three_and_four_byte_start_codes() -> None:
    data = b"\x00\x00\x00\x01\x67abc\x00\x00\x01\x68d\x00\x00\x01\x65efg"
    assert nal_units(data) == [
        b"\x00\x00\x00\x01\x67abc",
        b"\x00\x00\x01\x68d",
        b"\x00\x00\x01\x65efg",
    ]
    assert [nal_type(u) for u in nal_units(data)] == [7, 8, 5]
    assert nal_units(b"junk") == [b"junk"]
    assert nal_units(b"") == []
