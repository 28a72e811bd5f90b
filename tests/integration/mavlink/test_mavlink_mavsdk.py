"""MAVSDK (PyPI `mavsdk` 4.1.0, the native binding of MAVSDK's C++ core, unmodified)
flies the PX4 emulator: connect, arm, take off, offboard body velocity forward, read
position, battery and in-air state, land."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from typing import Any

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityBodyYawspeed
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from sketchpilot.drone.mavlink.wire import Flavour

pytestmark = pytest.mark.slow


async def until(what: Callable[[], Any], timeout_s: float, poll_s: float = 0.1) -> None:
    deadline = time.monotonic() + timeout_s
    while not await what():
        assert time.monotonic() < deadline, "timed out"
        await asyncio.sleep(poll_s)


def test_mavsdk_arms_takes_off_flies_offboard_forward_and_lands_the_px4_emulator(
    emulated_vehicle: Callable[..., AbstractAsyncContextManager[Any]],
) -> None:
    async def scenario() -> None:
        async with emulated_vehicle(Flavour.PX4, video=False) as rig:
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(config) as mavsdk:
                await mavsdk.add_any_connection(rig.url)
                system = await mavsdk.first_autopilot(timeout_s=10.0)
                assert system is not None
                action, offboard = ActionAsync(system), OffboardAsync(system)
                telemetry = TelemetryAsync(system)

                async def in_air() -> bool:
                    return bool(await telemetry.in_air())

                await action.arm()
                await action.takeoff()
                await until(in_air, 15)
                await until(lambda: _above(rig, 0.8), 15)
                start = rig.sim.last_truth.pose
                await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
                await offboard.start()
                await offboard.set_velocity_body(VelocityBodyYawspeed(0.6, 0.0, 0.0, 0.0))
                await asyncio.sleep(3.0)
                position = await telemetry.position()
                battery = await telemetry.battery()
                await offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
                await offboard.stop()
                end = rig.sim.last_truth.pose
                forward = (end.x_m - start.x_m) * math.cos(start.yaw_rad) + (
                    end.y_m - start.y_m
                ) * math.sin(start.yaw_rad)
                assert forward > 0.9, forward  # 0.6 m/s for 3 s, less the spin-up
                assert abs(position.relative_altitude_m - rig.sim.last_telemetry.altitude_m) < 0.3
                assert 47.39 < position.latitude_deg < 47.41
                assert 0 < battery.remaining_percent <= 100
                assert await in_air()

                await action.land()

                async def landed() -> bool:
                    return not await in_air()

                await until(landed, 20)
                assert rig.sim.last_telemetry.altitude_m < 0.1
                assert rig.emulator.vehicle.counters.setpoints > 40  # streamed at 20 Hz

    asyncio.run(asyncio.wait_for(scenario(), 90))


async def _above(rig: Any, height_m: float) -> bool:
    telemetry = rig.sim.last_telemetry
    return telemetry is not None and telemetry.altitude_m > height_m
