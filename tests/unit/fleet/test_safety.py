from __future__ import annotations

import pytest

from sketchpilot.command import Command
from sketchpilot.fleet.bus import BusConfig, BusMode, check_endpoint
from sketchpilot.fleet.safety import GroundAction, GroundWatch, GroundWatchParams, TwistWatchdog


def test_losing_the_last_ground_station_hovers_then_lands_after_the_documented_time() -> None:
    watch = GroundWatch(GroundWatchParams(land_after_s=10.0))
    watch.appeared("g1", 0.0)
    watch.appeared("g2", 0.0)
    assert watch.vanished("g1", 1.0) is GroundAction.NONE
    assert watch.vanished("g2", 2.0) is GroundAction.HOVER
    assert watch.check(11.9, airborne=True) is GroundAction.NONE
    assert watch.check(12.0, airborne=True) is GroundAction.LAND
    assert watch.check(13.0, airborne=True) is GroundAction.NONE  # once


def test_a_ground_station_that_returns_in_time_cancels_the_landing() -> None:
    watch = GroundWatch(GroundWatchParams(land_after_s=5.0))
    watch.appeared("g1", 0.0)
    watch.vanished("g1", 1.0)
    watch.appeared("g1b", 3.0)
    assert watch.connected and watch.check(100.0, airborne=True) is GroundAction.NONE


def test_a_node_that_never_had_a_ground_station_does_nothing() -> None:
    watch = GroundWatch()
    assert watch.vanished("g1", 0.0) is GroundAction.NONE
    assert watch.check(1000.0, airborne=True) is GroundAction.NONE


def test_a_landed_drone_is_not_landed_again() -> None:
    watch = GroundWatch(GroundWatchParams(land_after_s=1.0))
    watch.appeared("g", 0.0)
    watch.vanished("g", 0.0)
    assert watch.check(5.0, airborne=False) is GroundAction.NONE


def test_cmd_vel_expires_after_half_a_second_and_zero_is_hover() -> None:
    dog = TwistWatchdog(0.5)
    assert dog.command(0.0) is None
    dog.on_twist(Command(pitch=0.3), 1.0)
    assert dog.command(1.5) == Command(pitch=0.3)
    assert dog.command(1.51) is None
    dog.on_twist(Command(), 2.0)
    assert dog.command(2.1) is None


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bad_timeouts_are_refused(bad: float) -> None:
    with pytest.raises(ValueError):
        TwistWatchdog(bad)
    with pytest.raises(ValueError):
        GroundWatchParams(land_after_s=bad)


def test_bus_config_checks_endpoints_and_listens_only_where_told() -> None:
    assert check_endpoint("tcp/127.0.0.1:7447") == "tcp/127.0.0.1:7447"
    assert check_endpoint("tcp/[::1]:7447")
    for bad in ("127.0.0.1:7447", "tcp/127.0.0.1", "http://x:1", "tcp/a b:1", "tcp/h:99999"):
        with pytest.raises(ValueError):
            check_endpoint(bad)
    config = BusConfig(BusMode.PEER, connect=("tcp/127.0.0.1:7447",)).zenoh_config()
    assert config.get_json("listen/endpoints") == "[]"
    assert config.get_json("transport/link/tx/lease") == "2000"
    assert config.get_json("scouting/multicast/enabled") == "false"
    with pytest.raises(ValueError):
        BusConfig(BusMode.ROUTER, lease_ms=10)
