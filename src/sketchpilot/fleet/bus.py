"""Zenoh sessions for the fleet, and the hop from Zenoh's threads into asyncio.

`BusConfig` says how a session joins the network: a drone node is a *peer* that
connects to the ground station (and may listen for others, such as a ROS 2 machine's
zenoh-bridge-ros2dds); the ground station is a *router*, so that every node, script
and bridge connected to it sees every drone's topics. Multicast scouting is off unless
asked for (it would announce the drone on every interface), and so is gossip: traffic
goes through the router. The link lease is 2 s instead of Zenoh's 10 s, so a silent
network is noticed within about 2 s both ways. A node keeps retrying its connect
endpoints (every second at most), so it may start before the ground station, and
finds it again after a restart.

Zenoh calls subscriber callbacks on its own threads; a slow callback would hold up
every delivery. `Inbox` does the least there (a size check, a copy of the bytes) and
hands the rest to the event loop with `call_soon_threadsafe`.
"""

from __future__ import annotations

import asyncio
import enum
import json
import logging
import math
import re
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from sketchpilot.clock import Clock
from sketchpilot.errors import SketchpilotError

log = logging.getLogger(__name__)

DEFAULT_PORT = 7447
DEFAULT_LEASE_MS = 2000
# proto/address: tcp/127.0.0.1:7447, tcp/[::1]:7447, udp/10.0.0.5:7447, tcp/host:7447
_ENDPOINT = re.compile(r"(tcp|udp|tls|quic|ws)/(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):\d{1,5}")


class BusMode(enum.Enum):
    PEER = "peer"
    ROUTER = "router"


def check_endpoint(endpoint: str) -> str:
    """`endpoint` if it looks like a Zenoh locator (`tcp/HOST:PORT`).

    Raises:
        ValueError: otherwise.
    """
    if not isinstance(endpoint, str) or _ENDPOINT.fullmatch(endpoint) is None:
        raise ValueError(
            f"a Zenoh endpoint looks like tcp/192.168.1.10:{DEFAULT_PORT}, got {endpoint!r}"
        )
    port = int(endpoint.rsplit(":", 1)[1])
    if not 0 <= port <= 65535:
        raise ValueError(f"the port of {endpoint!r} must be 0-65535")
    return endpoint


@dataclass(frozen=True, slots=True)
class BusConfig:
    """mode: peer (a drone node, a script) or router (the ground station).
    listen / connect: Zenoh endpoints (`tcp/HOST:PORT`). lease_ms: how long a silent
    link lives (500-60000 ms). multicast: announce and find others by UDP multicast.

    Raises:
        ValueError: a bad endpoint or lease.
    """

    mode: BusMode
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    lease_ms: int = DEFAULT_LEASE_MS
    multicast: bool = False

    def __post_init__(self) -> None:
        for endpoint in (*self.listen, *self.connect):
            check_endpoint(endpoint)
        if isinstance(self.lease_ms, bool) or not 500 <= self.lease_ms <= 60_000:
            raise ValueError(f"lease_ms must be 500-60000, got {self.lease_ms!r}")

    def zenoh_config(self) -> zenoh.Config:
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps(self.mode.value))
        # An empty list: listen nowhere (Zenoh's peer default is every interface).
        config.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        config.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        config.insert_json5("connect/exit_on_failure", "false")
        config.insert_json5(
            "connect/retry", "{period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2}"
        )
        config.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast))
        config.insert_json5("scouting/gossip/enabled", "false")
        config.insert_json5("transport/link/tx/lease", str(self.lease_ms))
        return config


def open_session(config: BusConfig) -> zenoh.Session:
    """Open a Zenoh session (it connects in the background and keeps retrying).

    Raises:
        SketchpilotError: Zenoh refused, e.g. a listen endpoint already in use.
    """
    try:
        return zenoh.open(config.zenoh_config())
    except zenoh.ZError as exc:
        raise SketchpilotError(f"cannot start Zenoh: {exc}") from None


@dataclass(frozen=True, slots=True)
class Delivery:
    """One sample handed to the event loop: its key, bytes, and whether it was a DELETE."""

    key: str
    payload: bytes
    deleted: bool


class Inbox:
    """Zenoh callbacks that hand their samples to `handler` on the event loop.

    limit_bytes: larger payloads are refused on Zenoh's thread (`on_oversize` is then
    called on the loop with the key and the size), so a huge message costs no copy.
    """

    def __init__(
        self,
        loop: asyncio.AbstractEventLoop,
        handler: Callable[[Delivery], None],
        *,
        limit_bytes: int,
        on_oversize: Callable[[str, int], None] | None = None,
    ) -> None:
        self._loop = loop
        self._handler = handler
        self._limit_bytes = limit_bytes
        self._on_oversize = on_oversize

    def __call__(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        size = len(sample.payload)
        try:
            if size > self._limit_bytes:
                if self._on_oversize is not None:
                    self._loop.call_soon_threadsafe(self._on_oversize, key, size)
                return
            delivery = Delivery(
                key, sample.payload.to_bytes(), sample.kind == zenoh.SampleKind.DELETE
            )
            self._loop.call_soon_threadsafe(self._handler, delivery)
        except RuntimeError:
            pass  # the event loop has closed: we are shutting down


class BusDrops:
    """Bad input from the bus, counted by topic; one warning a second per topic."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self.counts: dict[str, int] = {}
        self._warned_s: dict[str, float] = {}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def drop(self, topic: str, reason: str) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        now_s = self._clock.now_s()
        if now_s - self._warned_s.get(topic, -math.inf) >= 1.0:
            self._warned_s[topic] = now_s
            log.warning(
                "dropped a message on %s (%d so far): %s", topic, self.counts[topic], reason
            )
