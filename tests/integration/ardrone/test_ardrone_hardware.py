"""Against a real AR.Drone 2.0 (skipped unless SKETCHPILOT_HARDWARE=1).

Join this computer to the drone's Wi-Fi, set the drone on level ground, and run
`SKETCHPILOT_HARDWARE=1 pytest tests/integration/ardrone/test_ardrone_hardware.py`.
The drone does not take off.
"""

from __future__ import annotations

import asyncio
import os

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.ardrone import open_ardrone

pytestmark = pytest.mark.hardware


def test_a_real_drone_connects_reports_landed_and_streams_video() -> None:
    host = os.environ.get("SKETCHPILOT_ARDRONE_HOST", "192.168.1.1")

    async def main() -> None:
        drone = await open_ardrone(host, clock=WallClock())
        try:
            telemetry = drone.last_telemetry
            assert telemetry is not None
            assert telemetry.state is DroneState.LANDED
            assert 0 < telemetry.battery_pct <= 100
            assert abs(telemetry.roll_rad) < 0.2 and abs(telemetry.pitch_rad) < 0.2
            frames = 0
            async with asyncio.timeout(10):
                async for frame in drone.frames():
                    assert frame.image.shape == (360, 640, 3)
                    frames += 1
                    if frames == 30:
                        break
        finally:
            await drone.close()

    asyncio.run(main())
