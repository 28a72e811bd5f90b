"""Clocks: time is an input.

Components never call `time.time()` or `asyncio.sleep` for their timing; they take a
`Clock`. `WallClock` is real time. `SimClock` is virtual time for running the simulator
faster than real time: waiters are woken in deadline order, and time advances only
when the event loop has nothing else ready, through an `advance` callback supplied by
whoever owns simulated time (the stepped simulator), which returns once the world has
reached the new time. `FakeClock` is a manually advanced clock for unit tests of pure
and session code.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import time
from collections.abc import Awaitable, Callable
from typing import Protocol


async def sleep_until_or_set(clock: Clock, deadline_s: float, event: asyncio.Event) -> None:
    """Sleep on `clock` until `deadline_s`, or until `event` is set, whichever is first
    (for loops that run on a period and also wake for new work)."""
    sleeper = asyncio.ensure_future(clock.sleep_until(deadline_s))
    woken = asyncio.ensure_future(event.wait())
    try:
        await asyncio.wait({sleeper, woken}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        sleeper.cancel()
        woken.cancel()


class Clock(Protocol):
    """A source of time in seconds, monotonic, with an origin of its own."""

    def now_s(self) -> float: ...

    async def sleep_until(self, deadline_s: float) -> None: ...

    async def sleep(self, duration_s: float) -> None: ...


class WallClock:
    """Real (monotonic) time."""

    def now_s(self) -> float:
        return time.monotonic()

    async def sleep_until(self, deadline_s: float) -> None:
        delay = deadline_s - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)

    async def sleep(self, duration_s: float) -> None:
        await asyncio.sleep(max(0.0, duration_s))


class FakeClock:
    """A clock that moves only when told to (for tests of pure and session code)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._now_s = start_s
        self._waiters: list[tuple[float, int, asyncio.Future[None]]] = []
        self._counter = itertools.count()

    def now_s(self) -> float:
        return self._now_s

    def advance(self, duration_s: float) -> None:
        """Move time forward and wake every waiter whose deadline has passed."""
        if duration_s < 0:
            raise ValueError(f"time cannot go backwards (advance by {duration_s})")
        self._now_s += duration_s
        while self._waiters and self._waiters[0][0] <= self._now_s:
            _, _, fut = heapq.heappop(self._waiters)
            if not fut.done():
                fut.set_result(None)

    async def sleep_until(self, deadline_s: float) -> None:
        if deadline_s <= self._now_s:
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._waiters, (deadline_s, next(self._counter), fut))
        await fut

    async def sleep(self, duration_s: float) -> None:
        await self.sleep_until(self._now_s + max(0.0, duration_s))


class SimClock:
    """Virtual time that runs as fast as the work allows.

    `run()` is the driver task: whenever the event loop has run everything that was
    ready (approximated by yielding `settle_yields` times), it takes the earliest
    deadline among the sleepers, calls `advance(t)` (the stepped simulator steps the
    world to time t, at most `max_step_s` ahead), sets the time and wakes the sleepers.
    Because every component sleeps on this clock, a closed-loop run is faster than real
    time and, given the same inputs and seeds, repeatable.
    """

    def __init__(
        self,
        advance: Callable[[float], Awaitable[None]] | None = None,
        *,
        start_s: float = 0.0,
        max_step_s: float = 0.01,
        settle_yields: int = 4,
    ) -> None:
        if max_step_s <= 0:
            raise ValueError(f"max_step_s must be > 0, got {max_step_s}")
        self._now_s = start_s
        self._advance = advance
        self._max_step_s = max_step_s
        self._settle_yields = settle_yields
        self._waiters: list[tuple[float, int, asyncio.Future[None]]] = []
        self._counter = itertools.count()

    def set_advance(self, advance: Callable[[float], Awaitable[None]]) -> None:
        self._advance = advance

    def now_s(self) -> float:
        return self._now_s

    async def sleep_until(self, deadline_s: float) -> None:
        if deadline_s <= self._now_s:
            await asyncio.sleep(0)
            return
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._waiters, (deadline_s, next(self._counter), fut))
        await fut

    async def sleep(self, duration_s: float) -> None:
        await self.sleep_until(self._now_s + max(0.0, duration_s))

    async def run(self, until_s: float | None = None) -> None:
        """Drive time forward until `until_s` (or forever); cancel to stop."""
        while until_s is None or self._now_s < until_s:
            for _ in range(self._settle_yields):
                await asyncio.sleep(0)
            self._drop_cancelled()
            if self._waiters:
                target = min(self._waiters[0][0], self._now_s + self._max_step_s)
            else:
                target = self._now_s + self._max_step_s
            if until_s is not None:
                target = min(target, until_s)
            if self._advance is not None:
                await self._advance(target)
            self._now_s = target
            while self._waiters and self._waiters[0][0] <= self._now_s:
                _, _, fut = heapq.heappop(self._waiters)
                if not fut.done():
                    fut.set_result(None)

    def _drop_cancelled(self) -> None:
        while self._waiters and self._waiters[0][2].done():
            heapq.heappop(self._waiters)
