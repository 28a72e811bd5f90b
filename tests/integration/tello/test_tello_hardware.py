"""A real Tello on this computer's Wi-Fi (run with SKETCHPILOT_HARDWARE=1). The drone
stays on the ground: these check the link, the replies, the state and the video."""

from __future__ import annotations

import asyncio

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello import open_tello

pytestmark = pytest.mark.hardware


def test_a_real_tello_answers_streams_its_state_and_its_video() -> None:
    async def scenario() -> None:
        drone = await open_tello(clock=WallClock())
        try:
            battery_pct = cmds.parse_battery_pct(await drone.request(cmds.battery()))
            assert 0 <= battery_pct <= 100
            version = cmds.parse_sdk_version(await drone.request(cmds.sdk()))
            assert version
            telemetry = await asyncio.wait_for(anext(drone.telemetry()), 5)
            assert telemetry.state is DroneState.LANDED
            assert abs(telemetry.battery_pct - battery_pct) <= 5
            frame = await asyncio.wait_for(anext(drone.frames()), 10)
            assert frame.image.shape == (720, 960, 3)
        finally:
            await drone.close()

    asyncio.run(asyncio.wait_for(scenario(), 60))
