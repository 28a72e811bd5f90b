"""sketchpilot's AR.Drone driver against the emulator and the real simulator, on loopback."""

from __future__ import annotations

import asyncio
import gc
import math
import time
from collections.abc import Awaitable, Callable
from contextlib import AbstractAsyncContextManager
from typing import Any

import numpy as np
import pytest

from sketchpilot.clock import WallClock
from sketchpilot.command import Command
from sketchpilot.drone.api import Drone, DroneState, Frame
from sketchpilot.drone.ardrone.config import ArdroneConfig, ArdronePorts
from sketchpilot.drone.ardrone.drone import ArdroneDrone, open_ardrone
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import CommandRejected, LinkLost
from sketchpilot.sim.emulate.ardrone import ArdroneEmulator

pytestmark = pytest.mark.slow


async def wait_for(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(0.02)


async def fly_for(drone: Drone, command: Command, duration_s: float) -> None:
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        drone.send(command)
        await asyncio.sleep(0.03)


def state_of(drone: Drone) -> DroneState | None:
    telemetry = drone.last_telemetry
    return telemetry.state if telemetry is not None else None


Scenario = Callable[[SimDrone, ArdroneEmulator, WallClock], Awaitable[None]]


@pytest.fixture
def run(
    emulated_ardrone: Callable[..., AbstractAsyncContextManager[Any]],
) -> Callable[[Scenario], None]:
    def run_scenario(scenario: Scenario) -> None:
        async def main() -> None:
            async with emulated_ardrone() as (sim, emulator, clock):
                await scenario(sim, emulator, clock)

        asyncio.run(main())

    return run_scenario


def test_connect_take_off_fly_forward_land_with_video_then_link_lost(
    run: Callable[[Scenario], None],
) -> None:
    async def scenario(sim: SimDrone, emulator: ArdroneEmulator, clock: WallClock) -> None:
        # Limits other than the defaults, to see them reach the drone.
        config = ArdroneConfig(euler_angle_max_rad=0.18, vz_max_m_s=1.0)
        # Without reconnecting, a lost link ends the streams for good.
        drone = await open_ardrone(
            "127.0.0.1",
            port_base=emulator.ports.port_base,
            clock=clock,
            config=config,
            reconnect=False,
        )
        try:
            assert emulator.peer.limits.euler_angle_max_rad == pytest.approx(0.18)
            assert emulator.peer.limits.vz_max_m_s == pytest.approx(1.0)
            assert emulator.peer.config["video:video_codec"] == "129"
            await fly_forward_and_back(drone, sim, emulator)
        finally:
            await drone.close()

    run(scenario)


async def fly_forward_and_back(
    drone: ArdroneDrone, sim: SimDrone, emulator: ArdroneEmulator
) -> None:
    """Take off, fly forward, turn left, land, check the video, stop the emulator."""
    frames: list[Frame] = []

    async def collect() -> None:
        async for frame in drone.frames():
            frames.append(frame)

    collector = asyncio.create_task(collect())
    assert state_of(drone) is DroneState.LANDED
    await drone.takeoff()
    await wait_for(lambda: state_of(drone) is DroneState.HOVERING, 15.0, "hovering")
    truth = sim.last_truth
    assert truth is not None and truth.pose.z_m > 0.7
    x0, y0 = truth.pose.x_m, truth.pose.y_m
    # Fly forward until the ground truth has moved 0.5 m (the paced simulator may run
    # slower than real time on a loaded machine: no fixed duration).
    deadline = time.monotonic() + 8.0
    while (t := sim.last_truth) is None or t.pose.x_m - x0 < 0.5:
        assert time.monotonic() < deadline, "the drone did not fly 0.5 m forward in 8 s"
        await fly_for(drone, Command(pitch=0.6), 0.1)
    telemetry = drone.last_telemetry
    assert telemetry is not None
    assert telemetry.vx_m_s > 0.3 and telemetry.pitch_rad > 0.05  # forward, nose down
    # 0.6 of 0.18 rad, flown by a simulator whose full command is 0.21 rad.
    assert telemetry.pitch_rad == pytest.approx(0.6 * 0.18, abs=0.02)
    truth = sim.last_truth
    assert truth is not None
    assert truth.pose.x_m - x0 >= 0.5  # the simulator's drone faces +x
    assert abs(truth.pose.y_m - y0) < 0.1
    yaw0 = truth.pose.yaw_rad

    def turned_rad() -> float:
        truth = sim.last_truth
        assert truth is not None
        return math.remainder(truth.pose.yaw_rad - yaw0, 2 * math.pi)

    deadline = time.monotonic() + 5.0
    while turned_rad() < 0.4:  # counter-clockwise is positive yaw
        assert turned_rad() > -0.05, "yaw left turned the drone clockwise"
        assert time.monotonic() < deadline, "the drone did not turn 0.4 rad left in 5 s"
        await fly_for(drone, Command(yaw_rate=0.5), 0.1)
    await drone.land()
    await wait_for(lambda: state_of(drone) is DroneState.LANDED, 15.0, "landed")
    truth = sim.last_truth
    assert truth is not None and truth.pose.z_m < 0.15
    # Video: decoded 640x360 pictures of the room, in frame order.
    assert len(frames) >= 60
    ids = [f.frame_id for f in frames]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    assert all(f.image.shape == (360, 640, 3) and f.image.dtype == np.uint8 for f in frames)
    assert float(frames[-1].image.std()) > 10.0
    assert drone.decoder.errors == 0
    # The emulator stops: the driver reports the loss within 2.5 s.
    await emulator.close()
    stopped = time.monotonic()
    with pytest.raises(LinkLost):
        async for _ in drone.telemetry():
            pass
    assert time.monotonic() - stopped < 2.5
    with pytest.raises(LinkLost):
        await collector
    with pytest.raises(LinkLost):
        await drone.takeoff()


def test_the_driver_gives_link_lost_when_nothing_answers() -> None:
    async def main() -> None:
        drone = ArdroneDrone(
            "127.0.0.1",
            clock=WallClock(),
            ports=ArdronePorts(40010),
            config=ArdroneConfig(connect_timeout_s=0.5),
        )
        started = time.monotonic()
        with pytest.raises(LinkLost, match="no answer"):
            await drone.connect()
        assert time.monotonic() - started < 1.5

    asyncio.run(main())


def test_giving_up_on_connect_releases_the_sockets() -> None:
    async def main() -> ArdroneDrone:
        drone = ArdroneDrone("127.0.0.1", clock=WallClock(), ports=ArdronePorts(40020))
        with pytest.raises(asyncio.TimeoutError):
            await asyncio.wait_for(drone.connect(), 0.2)
        with pytest.raises(CommandRejected, match="closed"):
            await drone.takeoff()
        return drone

    drone = asyncio.run(main())
    assert drone.session is not None and drone.session.phase.value == "closed"
    gc.collect()  # an unclosed socket would warn here, and warnings are errors


def test_a_second_driver_connects_after_the_first_one_closed(
    run: Callable[[Scenario], None],
) -> None:
    async def scenario(sim: SimDrone, emulator: ArdroneEmulator, clock: WallClock) -> None:
        for attempt in range(2):
            drone = await open_ardrone("127.0.0.1", port_base=emulator.ports.port_base, clock=clock)
            try:
                session = drone.session
                assert session is not None and session.navdata is not None
                assert state_of(drone) is DroneState.LANDED, (attempt, session.navdata)
                frame = await asyncio.wait_for(anext(aiter(drone.frames())), 5.0)
                assert frame.image.shape == (360, 640, 3)
            finally:
                await drone.close()

    run(scenario)
