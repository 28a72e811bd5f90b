from __future__ import annotations

import asyncio
import math

import pytest

from sketchpilot.clock import FakeClock
from sketchpilot.command import Command
from sketchpilot.drone.api import Drone
from sketchpilot.drone.ardrone import ArdroneConfig, ArdroneDrone, ArdronePorts
from sketchpilot.errors import CommandRejected


def test_the_default_ports_are_the_drones_own() -> None:
    ports = ArdronePorts()
    assert (ports.navdata, ports.video, ports.at, ports.control) == (5554, 5555, 5556, 5559)
    assert ArdronePorts(40000).at == 40006


@pytest.mark.parametrize("base", [0, -1, 65530, True, 1.5])
def test_bad_port_bases_are_refused(base: object) -> None:
    with pytest.raises(ValueError, match="port base"):
        ArdronePorts(base)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "changes",
    [
        {"euler_angle_max_rad": 0.6},
        {"euler_angle_max_rad": -0.1},
        {"euler_angle_max_rad": math.nan},
        {"vz_max_m_s": 3.0},
        {"yaw_rate_max_rad_s": 7.0},
        {"altitude_max_m": 0.0},
        {"video_codec": 0x80},
        {"command_period_s": 0.1},
        {"link_timeout_s": 0.01},
        {"config_retries": -1},
        {"command_timeout_s": "fast"},
    ],
)
def test_bad_configuration_values_are_refused(changes: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        ArdroneConfig(**changes)  # type: ignore[arg-type]


def test_the_configuration_sent_to_the_drone_is_in_its_units() -> None:
    items = dict(ArdroneConfig(vz_max_m_s=1.0, altitude_max_m=2.5, outdoor=True).config_items())
    assert ArdroneConfig().config_items()[0] == ("general:navdata_demo", "TRUE")
    assert items["control:control_vz_max"] == "1000"  # mm/s
    assert items["control:altitude_max"] == "2500"  # mm
    assert items["control:euler_angle_max"] == "0.2094"  # rad
    assert items["control:outdoor"] == "TRUE"
    assert items["video:video_codec"] == "129"  # H264_360P: 640x360


def test_the_drone_refuses_bad_arguments_and_use_before_connect() -> None:
    with pytest.raises(ValueError):
        ArdroneDrone("", clock=FakeClock())

    async def scenario() -> None:
        drone = ArdroneDrone("127.0.0.1", clock=FakeClock())
        with pytest.raises(ValueError, match="Command"):
            drone.send((0.1, 0.0, 0.0, 0.0))  # type: ignore[arg-type]
        with pytest.raises(CommandRejected, match="connect"):
            drone.send(Command())
        with pytest.raises(CommandRejected, match="connect"):
            await drone.takeoff()
        await drone.close()
        await drone.close()  # twice is fine
        with pytest.raises(CommandRejected, match="closed"):
            await drone.connect()

    asyncio.run(scenario())


def test_the_driver_implements_the_drone_interface() -> None:
    drone = ArdroneDrone("192.168.1.1", clock=FakeClock())
    assert isinstance(drone, Drone)
    assert (drone.camera.width_px, drone.camera.height_px) == (640, 360)
    assert drone.last_telemetry is None
