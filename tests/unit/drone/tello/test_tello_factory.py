from __future__ import annotations

import argparse

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.drone.factory import add_drone_arguments, build_drone
from sketchpilot.drone.tello import TelloDrone
from sketchpilot.drone.tello.transport import TelloAddress


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_drone_arguments(parser)
    return parser.parse_args(argv)


def test_drone_tello_builds_an_unconnected_driver_for_the_tellos_own_address() -> None:
    handle = build_drone(parse(["--drone", "tello"]), WallClock())
    assert isinstance(handle.drone, TelloDrone)
    assert handle.drone.address == TelloAddress("192.168.10.1", 8889, 8890, 11111)


def test_a_port_base_moves_all_three_ports_as_the_emulator_does() -> None:
    args = parse(["--drone", "tello", "--tello-host", "127.0.0.1", "--tello-port-base", "20000"])
    handle = build_drone(args, WallClock())
    assert isinstance(handle.drone, TelloDrone)
    assert handle.drone.address == TelloAddress("127.0.0.1", 20000, 20001, 22222)


@pytest.mark.parametrize("base", ["0", "64000", "-5"])
def test_a_port_base_out_of_range_is_a_value_error(base: str) -> None:
    with pytest.raises(ValueError, match="--tello-port-base"):
        build_drone(parse(["--drone", "tello", "--tello-port-base", base]), WallClock())


def test_an_empty_host_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="host"):
        build_drone(parse(["--drone", "tello", "--tello-host", ""]), WallClock())
