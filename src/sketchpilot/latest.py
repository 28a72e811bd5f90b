"""`Latest`: a single-slot, many-reader broadcast of the newest value.

Used for frames and telemetry: a producer publishes, every reader gets the newest value
each time one is newer than the last it saw. A slow reader skips values; nothing ever
queues. Closing it with an exception (for example `LinkLost`) ends every reader with
that exception.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Generic, TypeVar

T = TypeVar("T")


class Latest(Generic[T]):
    def __init__(self) -> None:
        self._value: T | None = None
        self._version = 0
        self._waiters: list[asyncio.Future[None]] = []
        self._error: BaseException | None = None
        self._closed = False

    @property
    def value(self) -> T | None:
        """The newest value, or None before the first."""
        return self._value

    @property
    def version(self) -> int:
        """How many values have been published."""
        return self._version

    @property
    def closed(self) -> bool:
        return self._closed

    def publish(self, value: T) -> None:
        """Make `value` the newest and wake the readers (call from the event loop thread)."""
        if self._closed:
            return
        self._value = value
        self._version += 1
        self._wake_all()

    def close(self, error: BaseException | None = None) -> None:
        """End every reader: with `error` raised, or a plain end of iteration."""
        if self._closed:
            return
        self._closed = True
        self._error = error
        self._wake_all()

    def _wake_all(self) -> None:
        waiters, self._waiters = self._waiters, []
        for fut in waiters:
            if not fut.done():
                fut.set_result(None)

    async def next(self, after_version: int) -> tuple[int, T]:
        """Wait for a value newer than `after_version`; returns (version, value).

        Raises:
            StopAsyncIteration: closed without an error.
            BaseException: the error it was closed with.
        """
        while self._version <= after_version and not self._closed:
            fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
            self._waiters.append(fut)
            await fut
        if self._closed:
            if self._error is not None:
                raise self._error
            raise StopAsyncIteration
        assert self._value is not None
        return self._version, self._value

    async def __aiter__(self) -> AsyncIterator[T]:
        seen = 0
        while True:
            try:
                seen, value = await self.next(seen)
            except StopAsyncIteration:
                return
            yield value
