"""Shared by the Tello integration tests: the emulator on the real simulator."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager

from sketchpilot.clock import WallClock
from sketchpilot.drone.sim import SimDrone
from sketchpilot.geometry import Pose
from sketchpilot.sim.emulate.tello import TelloEmulator, TelloEmulatorConfig, tello_sim_config


@asynccontextmanager
async def running_emulator(
    clock: WallClock, **config: float | int
) -> AsyncIterator[tuple[TelloEmulator, SimDrone]]:
    sim = SimDrone(tello_sim_config(160, 120), clock=clock, paced=True)
    emulator = TelloEmulator(
        sim,
        clock=clock,
        config=TelloEmulatorConfig(**{"command_port": 0, **config}),  # type: ignore[arg-type]
        truth=lambda: sim.last_truth,
    )
    await emulator.start()
    try:
        yield emulator, sim
    finally:
        await emulator.close()


async def wait_for(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    async def poll() -> None:
        while not condition():
            await asyncio.sleep(0.02)

    try:
        await asyncio.wait_for(poll(), timeout_s)
    except TimeoutError:
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}") from None


def pose_of(sim: SimDrone) -> Pose:
    truth = sim.last_truth
    assert truth is not None
    return truth.pose
