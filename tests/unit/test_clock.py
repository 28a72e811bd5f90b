from __future__ import annotations

import asyncio

from sketchpilot.clock import FakeClock, SimClock


def test_fake_clock_wakes_sleepers_in_deadline_order() -> None:
    async def scenario() -> list[str]:
        clock = FakeClock()
        order: list[str] = []

        async def sleeper(name: str, t: float) -> None:
            await clock.sleep_until(t)
            order.append(name)

        tasks = [asyncio.create_task(sleeper("b", 2.0)), asyncio.create_task(sleeper("a", 1.0))]
        await asyncio.sleep(0)
        clock.advance(1.5)
        await asyncio.sleep(0)
        assert order == ["a"]
        clock.advance(1.0)
        await asyncio.gather(*tasks)
        return order

    assert asyncio.run(scenario()) == ["a", "b"]


def test_sim_clock_runs_faster_than_real_time_and_calls_advance_in_order() -> None:
    async def scenario() -> tuple[list[float], float]:
        advanced: list[float] = []

        async def advance(t: float) -> None:
            advanced.append(t)

        clock = SimClock(advance, max_step_s=0.01)
        ticks: list[float] = []

        async def ticker() -> None:
            for _ in range(50):
                await clock.sleep(0.01)
                ticks.append(clock.now_s())

        task = asyncio.create_task(ticker())
        loop = asyncio.get_running_loop()
        start = loop.time()
        await clock.run(until_s=1.0)
        await task
        return advanced, loop.time() - start

    advanced, wall_s = asyncio.run(scenario())
    assert advanced == sorted(advanced)
    assert abs(advanced[-1] - 1.0) < 1e-9
    assert wall_s < 1.0
