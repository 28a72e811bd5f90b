"""SimDrone over its child process: stepped time, frames with ground truth, bad input,
and a killed child giving LinkLost rather than a hang."""

from __future__ import annotations

import asyncio
import dataclasses
import math
import os
import signal
from collections.abc import Awaitable, Callable

import pytest

from sketchpilot.clock import FakeClock, SimClock, WallClock
from sketchpilot.command import Command
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.station import Station
from sketchpilot.drone.api import Drone, DroneState, Frame, Telemetry
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import CommandRejected, LinkLost
from sketchpilot.events import EventBus
from sketchpilot.geometry import Pose
from sketchpilot.sim.config import SimConfig


def small_camera() -> SimConfig:
    """A small camera where the test is not about the image (cheaper to render)."""
    return SimConfig(camera=dataclasses.replace(SimConfig().camera, width_px=160, height_px=90))


async def with_stepped_drone(
    body: Callable[[SimDrone, SimClock], Awaitable[None]], config: SimConfig | None = None
) -> None:
    clock = SimClock(start_s=100.0)
    drone = SimDrone(config if config is not None else small_camera(), clock=clock, paced=False)
    clock.set_advance(drone.advance_to)
    await drone.connect()
    ticker = asyncio.create_task(clock.run())
    try:
        await body(drone, clock)
    finally:
        ticker.cancel()
        with pytest.raises((asyncio.CancelledError, LinkLost)):
            await ticker
        await drone.close()


def test_sim_drone_implements_the_drone_interface() -> None:
    drone = SimDrone(clock=FakeClock(), paced=False)
    assert isinstance(drone, Drone)
    assert (drone.camera.width_px, drone.camera.height_px, drone.camera.fps) == (640, 360, 30.0)
    assert {"fire_alarm", "ball"} <= set(drone.world.names)


def test_a_stepped_flight_streams_frames_with_matching_ground_truth_on_the_sim_clock() -> None:
    async def body(drone: SimDrone, clock: SimClock) -> None:
        tel = drone.last_telemetry
        assert tel is not None and tel.state is DroneState.LANDED and tel.time_s == 100.0
        await drone.takeoff()
        frames: list[Frame] = []
        async for frame in drone.frames():
            frames.append(frame)
            drone.send(Command.hover())
            if clock.now_s() >= 104.0:
                break
        assert drone.last_telemetry is not None
        assert drone.last_telemetry.state is DroneState.HOVERING
        assert drone.last_telemetry.altitude_m == pytest.approx(1.0, abs=0.2)
        # 30 fps of simulated time, each frame with its truth (same id and time).
        ids = [f.frame_id for f in frames]
        assert ids == sorted(ids) and len(set(ids)) == len(ids)
        assert ids[-1] - ids[0] >= 115
        last = frames[-1]
        truth = last.truth  # on the frame itself
        assert truth is not None and truth.frame_id == last.frame_id
        assert truth.time_s == pytest.approx(last.time_s)
        assert 100.0 <= frames[0].time_s < last.time_s <= clock.now_s() + 1e-9
        assert last.image.shape == (360, 640, 3)
        assert truth.object("ball").visible  # the pad faces the cabinet and ball
        assert drone.last_truth is not None

    asyncio.run(with_stepped_drone(body, SimConfig()))


def test_commands_cross_the_process_boundary_and_move_the_drone() -> None:
    async def body(drone: SimDrone, clock: SimClock) -> None:
        await drone.reset(Pose(-2.0, 1.5, 1.0, 0.0))
        samples: set[float] = set()
        for _ in range(150):
            drone.send(Command(pitch=0.5))
            await clock.sleep(0.01)
            if drone.last_telemetry is not None:
                samples.add(drone.last_telemetry.time_s)
        # Telemetry at its configured rate (50 Hz) of simulated time.
        assert 70 <= len(samples) <= 80
        tel = drone.last_telemetry
        truth = drone.last_truth
        assert tel is not None and truth is not None
        assert tel.state is DroneState.FLYING and tel.vx_m_s > 0.4
        assert truth.pose.x_m > -1.6

    asyncio.run(with_stepped_drone(body))


def test_commands_while_landed_do_nothing_and_takeoff_after_emergency_is_rejected() -> None:
    async def body(drone: SimDrone, clock: SimClock) -> None:
        start = drone.last_truth
        assert start is not None
        for _ in range(100):
            drone.send(Command(pitch=1.0, vz=1.0))
            await clock.sleep(0.01)
        now = drone.last_truth
        assert now is not None
        assert math.dist((now.pose.x_m, now.pose.y_m, now.pose.z_m),
                         (start.pose.x_m, start.pose.y_m, start.pose.z_m)) < 1e-3  # fmt: skip
        await drone.emergency()
        await clock.sleep(0.1)
        with pytest.raises(CommandRejected, match="emergency"):
            await drone.takeoff()
        await drone.reset()
        await clock.sleep(0.1)
        tel = drone.last_telemetry
        assert tel is not None and tel.state is DroneState.LANDED

    asyncio.run(with_stepped_drone(body))


def test_bad_input_is_rejected_with_value_error() -> None:
    async def body(drone: SimDrone, clock: SimClock) -> None:
        with pytest.raises(ValueError):
            drone.send(Command(pitch=math.nan))
        with pytest.raises(ValueError):
            drone.send(Command(roll=1.5))
        with pytest.raises(ValueError, match="Command"):
            drone.send((0.0, 0.5, 0.0, 0.0))  # type: ignore[arg-type]
        with pytest.raises(ValueError, match="outside the room"):
            await drone.reset(Pose(20.0, 0.0, 1.0, 0.0))
        with pytest.raises(ValueError, match="inside 'cabinet'"):
            await drone.reset(Pose(2.5, 0.6, 0.5, 0.0))
        with pytest.raises(ValueError, match="finite"):
            await drone.advance_to(math.nan)
        assert drone.last_telemetry is not None

    asyncio.run(with_stepped_drone(body))


def test_calls_before_connect_are_rejected_and_close_is_idempotent() -> None:
    async def main() -> None:
        drone = SimDrone(clock=FakeClock(), paced=False)
        with pytest.raises(CommandRejected, match="connect"):
            await drone.takeoff()
        with pytest.raises(CommandRejected, match="connect"):
            drone.send(Command.hover())
        await drone.close()
        await drone.close()
        with pytest.raises(CommandRejected):
            await drone.connect()

    asyncio.run(main())


def test_killing_the_child_gives_link_lost_not_a_hang() -> None:
    async def main() -> None:
        clock = FakeClock()
        drone = SimDrone(small_camera(), clock=clock, paced=False)
        await drone.connect()
        frames = drone.frames()
        telemetry = drone.telemetry()
        assert isinstance(await anext(frames), Frame)
        assert isinstance(await anext(telemetry), Telemetry)
        pid = drone.child_pid
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        with pytest.raises(LinkLost):
            await asyncio.wait_for(anext(frames), 10.0)
        with pytest.raises(LinkLost):
            await asyncio.wait_for(anext(telemetry), 10.0)
        with pytest.raises(LinkLost):
            await drone.takeoff()
        with pytest.raises(LinkLost):
            drone.send(Command.hover())
        with pytest.raises(LinkLost):
            await drone.advance_to(1.0)
        await drone.close()

    asyncio.run(main())


def test_killing_the_child_during_an_advance_fails_it_with_link_lost() -> None:
    async def main() -> None:
        drone = SimDrone(clock=FakeClock(), paced=False)  # full size: slow to render
        await drone.connect()
        pid = drone.child_pid
        assert pid is not None
        advance = asyncio.create_task(drone.advance_to(60.0))  # renders for a while
        await asyncio.sleep(0.3)
        os.kill(pid, signal.SIGKILL)
        with pytest.raises(LinkLost):
            await asyncio.wait_for(advance, 10.0)
        await drone.close()

    asyncio.run(main())


@pytest.mark.slow
def test_a_paced_drone_streams_frames_in_real_time_and_reports_a_killed_child() -> None:
    async def main() -> None:
        clock = WallClock()
        drone = SimDrone(small_camera(), clock=clock, paced=True)
        await drone.connect()
        try:
            with pytest.raises(CommandRejected, match="stepped"):
                await drone.advance_to(clock.now_s() + 1)
            start = clock.now_s()
            frames = []
            async for frame in drone.frames():
                frames.append(frame)
                if clock.now_s() - start > 1.5:
                    break
            # Frame times are on the wall clock, and follow it.
            assert abs(frames[-1].time_s - clock.now_s()) < 0.5
            span = frames[-1].time_s - frames[0].time_s
            assert span > 1.0
            assert len(frames) >= 5  # 30 fps wanted; a loaded machine drops some
            assert drone.last_telemetry is not None
            pid = drone.child_pid
            assert pid is not None
            os.kill(pid, signal.SIGKILL)
            with pytest.raises(LinkLost):
                async for _ in drone.frames():
                    pass
            with pytest.raises(LinkLost):
                await drone.land()
        finally:
            await drone.close()

    asyncio.run(main())


def test_a_simulator_that_does_not_start_in_time_is_link_lost() -> None:
    async def main() -> None:
        drone = SimDrone(SimConfig(start_timeout_s=0.01), clock=FakeClock(), paced=False)
        with pytest.raises(LinkLost, match="did not start within"):
            await drone.connect()
        with pytest.raises(LinkLost):
            await drone.takeoff()
        await drone.close()

    asyncio.run(main())


def test_reset_is_refused_in_the_air_and_the_drone_flies_on() -> None:
    # The simulator's reset would put a flying drone back on its pad at once (and a
    # real AR.Drone's would land it): the station refuses it while the drone flies.
    async def body(drone: SimDrone, clock: SimClock) -> None:
        station = Station(drone, clock, Arbiter(), EventBus())
        await station.takeoff("ada")
        await clock.sleep(2.0)
        tel = drone.last_telemetry
        assert tel is not None and tel.state.airborne
        with pytest.raises(CommandRejected, match="this one is flying: press Land first"):
            await station.reset("ada")
        await clock.sleep(0.2)
        tel = drone.last_telemetry
        assert tel is not None and tel.state.airborne and tel.altitude_m > 0.5
        await station.emergency("ada")
        await clock.sleep(0.5)
        await station.reset("ada")  # after an emergency it is what reset is for
        await clock.sleep(0.1)
        tel = drone.last_telemetry
        assert tel is not None and tel.state is DroneState.LANDED

    asyncio.run(with_stepped_drone(body))
