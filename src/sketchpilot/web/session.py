"""One connected browser: its identity, its message budget and its outbox; and the
hub's parameters, most of which are such budgets."""

from __future__ import annotations

import asyncio
import math
from collections import deque
from dataclasses import dataclass, field

from sketchpilot.sketch import check_speed_limit
from sketchpilot.web.messages import ClientInfo, ServerMessage, encode

# A client with more than `flood_drops` messages dropped within this many seconds floods.
FLOOD_WINDOW_S = 5.0


@dataclass(frozen=True, slots=True)
class HubParams:
    """state_rate_hz: periodic state messages, 10-100 a second.
    rate_per_s, burst: each client's message budget (a token bucket).
    outbox: messages kept for a client that reads slowly (older ones are dropped).
    flood_drops: a client with more messages dropped than this within FLOOD_WINDOW_S
    is flooding and is disconnected (a page never comes near its budget).
    low_battery_pct: below this the users are told to land.
    speed_limit: the initial speed limit, a fraction in [0, 1].
    """

    state_rate_hz: float = 10.0
    # A page holding all three pads sends about 3 x 30 stroke messages a second.
    rate_per_s: float = 150.0
    burst: float = 300.0
    outbox: int = 64
    flood_drops: int = 100
    low_battery_pct: float = 20.0
    speed_limit: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.state_rate_hz) and 10.0 <= self.state_rate_hz <= 100.0):
            raise ValueError(f"state_rate_hz must be 10-100, got {self.state_rate_hz}")
        if not (self.rate_per_s > 0 and self.burst >= 1 and self.outbox >= 4):
            raise ValueError("rate_per_s and burst must be positive, outbox at least 4")
        if self.flood_drops < 1:
            raise ValueError(f"flood_drops must be at least 1, got {self.flood_drops}")
        check_speed_limit(self.speed_limit)


@dataclass(slots=True)
class QuietLog:
    """At most one log line per key (a client's address) every `every_s` seconds, so
    that a client sending garbage (or reconnecting to send more) cannot fill the log."""

    every_s: float
    until_s: dict[str, float] = field(default_factory=dict)

    def allows(self, key: str, now_s: float) -> bool:
        """True (and the key goes quiet for `every_s`) when `key` may log a line now."""
        if now_s < self.until_s.get(key, -math.inf):
            return False
        if len(self.until_s) > 1000:  # forget the quiet periods that are over
            self.until_s = {k: t for k, t in self.until_s.items() if t > now_s}
        self.until_s[key] = now_s + self.every_s
        return True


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
    # The client's network address (for the log), "" when unknown.
    peer: str = ""

    def send(self, message: ServerMessage) -> None:
        """Queue a message (never blocks; the oldest is dropped if the client lags)."""
        self.send_text(encode(message))

    def send_text(self, text: str) -> None:
        """Queue an encoded message (for a broadcast, encoded once for everyone)."""
        if not self.closed:
            self.outbox.append(text)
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
