"""The 100 Hz loop on a fake clock: every tick sends, lateness is measured, faults hover."""

from __future__ import annotations

import asyncio

import pytest

from sketchpilot.clock import FakeClock
from sketchpilot.command import ALL_AXES, Axis, Command, PartialCommand
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.loop import AssistStatus, ControlLoop, LatenessStats
from sketchpilot.errors import LinkLost
from sketchpilot.geometry import BoxPx
from sketchpilot.sketch import Pad
from web_fakes import FakeDrone


class ScriptedAssist:
    """An assist that yaws at a fixed rate, or fails when told to."""

    def __init__(self) -> None:
        self.fail = False
        self.calls: list[str] = []

    def autopilot_command(self, now_s: float) -> PartialCommand | None:
        if self.fail:
            raise RuntimeError("tracker exploded")
        return PartialCommand(yaw_rate=0.25, vz=0.0)

    def pilot_axes(self) -> frozenset[Axis]:
        return frozenset({Axis.ROLL, Axis.PITCH})

    @property
    def steering(self) -> bool:
        return True

    def select_target(self, box_px: BoxPx, image_size_px: tuple[int, int], now_s: float) -> None:
        self.calls.append("select")

    def stop(self, now_s: float) -> None:
        self.calls.append("stop")

    def go(self, now_s: float) -> None:
        self.calls.append("go")

    def status(self) -> AssistStatus:
        return AssistStatus(mode="TRACKING")


async def _run_for(clock: FakeClock, loop: ControlLoop, seconds: float, step_s: float) -> None:
    task = asyncio.create_task(loop.run())
    await asyncio.sleep(0)
    for _ in range(round(seconds / step_s)):
        clock.advance(step_s)
        for _ in range(3):
            await asyncio.sleep(0)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task


def test_loop_sends_one_command_per_tick_at_100_hz() -> None:
    clock = FakeClock()
    drone = FakeDrone(clock)
    loop = ControlLoop(drone, Arbiter(), clock)
    asyncio.run(_run_for(clock, loop, 1.0, 0.001))
    # ticks at 0, 10 ms, ..., 1000 ms
    assert 100 <= drone.commands_sent <= 101
    assert loop.lateness.percentile_s(99) < 0.0011


def test_late_ticks_are_measured_and_skipped_not_burst() -> None:
    clock = FakeClock()
    drone = FakeDrone(clock)
    loop = ControlLoop(drone, Arbiter(), clock)
    asyncio.run(_run_for(clock, loop, 1.0, 0.05))
    # The clock jumps 50 ms at a time: one send per jump, each about 40 ms late.
    assert 20 <= drone.commands_sent <= 22
    assert loop.lateness.skipped_ticks > 50
    assert loop.lateness.percentile_s(99) == pytest.approx(0.04, abs=0.011)


def test_loop_flies_the_merged_pilot_and_autopilot_command() -> None:
    clock = FakeClock()
    drone = FakeDrone(clock)
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, Command(roll=0.5), 0.0, start=True)
    arbiter.stroke("a", Pad.ALTITUDE, Command(vz=0.9), 0.0, start=True)
    loop = ControlLoop(drone, arbiter, clock, assist=ScriptedAssist())
    # vz is the autopilot's in this mode: the pilot's climb is ignored.
    assert loop.tick(0.1) == Command(roll=0.5, yaw_rate=0.25)
    assert drone.command == Command(roll=0.5, yaw_rate=0.25)


def test_a_failing_autopilot_hovers_on_its_axes_and_the_loop_goes_on() -> None:
    clock = FakeClock()
    drone = FakeDrone(clock)
    assist = ScriptedAssist()
    loop = ControlLoop(drone, Arbiter(), clock, assist=assist)
    assist.fail = True
    assert loop.tick(0.0).is_hover
    assist.fail = False
    assert loop.tick(0.01) == Command(yaw_rate=0.25)


def test_dead_man_on_the_simulated_clock_hovers_a_stroke_that_is_not_refreshed() -> None:
    clock = FakeClock()
    drone = FakeDrone(clock)
    arbiter = Arbiter()
    loop = ControlLoop(drone, arbiter, clock)

    async def scenario() -> tuple[Command, Command]:
        task = asyncio.create_task(loop.run())
        await asyncio.sleep(0)
        arbiter.stroke("a", Pad.TRANSLATE, Command(pitch=0.5), clock.now_s(), start=True)
        for _ in range(29):
            clock.advance(0.01)
            await asyncio.sleep(0)
        during = drone.command
        for _ in range(3):
            clock.advance(0.01)
            await asyncio.sleep(0)
        task.cancel()
        return during, drone.command

    during, after = asyncio.run(scenario())
    assert during == Command(pitch=0.5)
    assert after.is_hover


def test_rate_outside_1_to_1000_hz_is_refused() -> None:
    clock = FakeClock()
    with pytest.raises(ValueError, match="control rate"):
        ControlLoop(FakeDrone(clock), Arbiter(), clock, rate_hz=0.0)


def test_lateness_percentiles_follow_the_samples() -> None:
    stats = LatenessStats(capacity=100)
    for k in range(200):
        stats.add(k / 1000)
    # only the newest 100 are kept: 0.100 .. 0.199
    assert stats.percentile_s(0) == pytest.approx(0.100)
    assert stats.percentile_s(99) == pytest.approx(0.198)
    assert stats.ticks == 200
    with pytest.raises(ValueError):
        stats.percentile_s(101)


def test_all_axes_are_the_pilots_without_an_assist() -> None:
    assert frozenset({"roll", "pitch", "vz", "yaw_rate"}) == ALL_AXES


class LostDrone(FakeDrone):
    """A drone whose link has gone: every send raises LinkLost."""

    def send(self, command: Command) -> None:
        self.commands_sent += 1
        raise LinkLost("the drone stopped answering")


def test_a_drone_that_refuses_commands_does_not_stop_the_loop() -> None:
    clock = FakeClock()
    drone = LostDrone(clock)
    loop = ControlLoop(drone, Arbiter(), clock)
    asyncio.run(_run_for(clock, loop, 0.1, 0.01))
    assert drone.commands_sent >= 10
