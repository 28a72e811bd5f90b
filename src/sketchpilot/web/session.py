"""One connected browser: its identity, its message budget and its outbox."""

from __future__ import annotations

import asyncio
import math
from collections import deque
from dataclasses import dataclass, field

from sketchpilot.web.messages import ClientInfo, ServerMessage, encode


@dataclass(slots=True)
class TokenBucket:
    """`rate_per_s` tokens a second up to `burst`; `take(now_s)` spends one if it can."""

    rate_per_s: float
    burst: float
    tokens: float = math.nan
    updated_s: float = math.nan

    def take(self, now_s: float) -> bool:
        if math.isnan(self.tokens):
            self.tokens, self.updated_s = self.burst, now_s
        elapsed = max(0.0, now_s - self.updated_s)
        self.tokens = min(self.burst, self.tokens + elapsed * self.rate_per_s)
        self.updated_s = now_s
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


@dataclass(eq=False, slots=True)
class ClientSession:
    """One browser: its identity, its message budget and what waits to be sent to it."""

    info: ClientInfo
    bucket: TokenBucket
    outbox: deque[str]
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    closed: bool = False
    last_notice_s: dict[str, float] = field(default_factory=dict)
    # Messages dropped over budget since drops_since_s; flooding: far over it, for long.
    drops: int = 0
    drops_since_s: float = -math.inf
    flooding: bool = False

    def send(self, message: ServerMessage) -> None:
        """Queue a message (never blocks; the oldest is dropped if the client lags)."""
        if not self.closed:
            self.outbox.append(encode(message))
            self.wake.set()

    async def next_batch(self) -> list[str]:
        """Wait for queued messages and take them all (empty once closed)."""
        while not self.outbox and not self.closed:
            self.wake.clear()
            await self.wake.wait()
        batch = list(self.outbox)
        self.outbox.clear()
        return batch

    def close(self) -> None:
        self.closed = True
        self.wake.set()
