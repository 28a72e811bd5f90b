from __future__ import annotations

import asyncio

import pytest

from sketchpilot.errors import LinkLost
from sketchpilot.latest import Latest


def test_a_slow_reader_gets_only_the_newest_value() -> None:
    async def scenario() -> list[int]:
        latest: Latest[int] = Latest()
        got: list[int] = []

        async def reader() -> None:
            async for value in latest:
                got.append(value)
                await asyncio.sleep(0.02)

        task = asyncio.create_task(reader())
        latest.publish(1)
        await asyncio.sleep(0.005)
        for i in range(2, 10):
            latest.publish(i)
        await asyncio.sleep(0.05)
        latest.close()
        await task
        return got

    got = asyncio.run(scenario())
    assert got == [1, 9]


def test_closing_with_an_error_ends_every_reader_with_it() -> None:
    async def scenario() -> None:
        latest: Latest[int] = Latest()

        async def reader() -> None:
            async for _ in latest:
                pass

        tasks = [asyncio.create_task(reader()) for _ in range(3)]
        await asyncio.sleep(0)
        latest.close(LinkLost("simulator died"))
        for task in tasks:
            with pytest.raises(LinkLost):
                await task

    asyncio.run(scenario())
