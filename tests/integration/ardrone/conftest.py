from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.drone.sim import SimDrone
from sketchpilot.sim.emulate.ardrone import ArdroneEmulator, EmulatorConfig

Rig = tuple[SimDrone, ArdroneEmulator, WallClock]


@contextlib.asynccontextmanager
async def _emulated(**config: object) -> AsyncIterator[Rig]:
    """The paced simulator behind the AR.Drone emulator, on free loopback ports."""
    clock = WallClock()
    sim = SimDrone(clock=clock, paced=True)
    await sim.connect()
    emulator = ArdroneEmulator(
        sim,
        clock=clock,
        config=EmulatorConfig(port_base=0, **config),  # type: ignore[arg-type]
    )
    try:
        await emulator.start()
        yield sim, emulator, clock
    finally:
        await emulator.close()
        await sim.close()


@pytest.fixture
def emulated_ardrone() -> Callable[..., AbstractAsyncContextManager[Rig]]:
    return _emulated
