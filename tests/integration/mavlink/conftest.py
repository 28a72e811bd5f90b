from __future__ import annotations

import contextlib
import socket
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager
from dataclasses import dataclass

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.drone.mavlink.wire import Flavour
from sketchpilot.drone.sim import SimDrone
from sketchpilot.sim.emulate.mavlink import EmulatorConfig, MavlinkEmulator, VehicleConfig


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@dataclass
class Rig:
    """The paced simulator behind the MAVLink emulator; a ground station listens on
    127.0.0.1:gcs_port (the emulator's out port) and video goes to video_port."""

    sim: SimDrone
    emulator: MavlinkEmulator
    clock: WallClock
    gcs_port: int
    video_port: int

    @property
    def url(self) -> str:
        return f"udpin://127.0.0.1:{self.gcs_port}"


@contextlib.asynccontextmanager
async def _emulated(
    flavour: Flavour, *, video: bool = True, arm_denied_reason: str | None = None
) -> AsyncIterator[Rig]:
    clock = WallClock()
    sim = SimDrone(clock=clock, paced=True)
    await sim.connect()
    gcs_port, video_port = free_udp_port(), free_udp_port()
    emulator = MavlinkEmulator(
        sim,
        clock=clock,
        vehicle=VehicleConfig(
            flavour=flavour,
            video_port=video_port,
            arm_denied_reason=arm_denied_reason,
            takeoff_altitude_m=1.0,
        ),
        config=EmulatorConfig(local_port=0, out_port=gcs_port, video_port=video_port, video=video),
    )
    try:
        await emulator.start()
        yield Rig(sim, emulator, clock, gcs_port, video_port)
    finally:
        await emulator.close()
        await sim.close()


@pytest.fixture
def emulated_vehicle() -> Callable[..., AbstractAsyncContextManager[Rig]]:
    return _emulated
