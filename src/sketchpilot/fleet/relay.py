"""`PageClients`: the node's side of the page's channel.

The ground station relays each browser of a drone's page as one client: on
`page/<id>/up` an empty payload opens it, text is one page message (`web/messages.py`),
a DELETE closes it; what the page should get goes back on `page/<id>/down`. Each client
is one `ClientSession` of the flight's hub, exactly as a WebSocket is in `serve`: the
same validation, rate limit, pilot lease and safety buttons. Messages of a client are
handled in order; a client silent for `idle_s` (the page pings every second) or one
that floods is closed, which ends its strokes and its lease.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass, field

import zenoh

from sketchpilot.clock import Clock
from sketchpilot.fleet.bus import BusDrops, Delivery
from sketchpilot.fleet.core import LocalFlight
from sketchpilot.fleet.keys import DroneKeys, page_key_parts
from sketchpilot.web.session import ClientSession

log = logging.getLogger(__name__)

# Messages of one client waiting to be handled; more are dropped (and counted).
INBOX_MESSAGES = 256


@dataclass(eq=False, slots=True)
class _Client:
    session: ClientSession
    inbox: asyncio.Queue[str | None]
    seen_s: float
    tasks: list[asyncio.Task[None]] = field(default_factory=list)


class PageClients:
    """The page clients of one node (see the module docstring)."""

    def __init__(
        self,
        flight: LocalFlight,
        session: zenoh.Session,
        keys: DroneKeys,
        clock: Clock,
        drops: BusDrops,
        idle_s: float,
    ) -> None:
        self._flight = flight
        self._session = session
        self._keys = keys
        self._clock = clock
        self._drops = drops
        self._idle_s = idle_s
        self._clients: dict[str, _Client] = {}

    def __len__(self) -> int:
        return len(self._clients)

    def on_up(self, delivery: Delivery) -> None:
        """One sample from `page/*/up` (on the event loop)."""
        parts = page_key_parts(delivery.key)
        if parts is None or parts[0] != self._keys.name or parts[2] != "up":
            return
        client_id = parts[1]
        if delivery.deleted:
            # Closed after what it sent before (a button pressed just before leaving).
            known = self._clients.get(client_id)
            if known is not None:
                with contextlib.suppress(asyncio.QueueFull):
                    known.inbox.put_nowait(None)
            return
        client = self._clients.get(client_id) or self._open(client_id)
        client.seen_s = self._clock.now_s()
        if not delivery.payload:
            return  # the opening message
        try:
            text = delivery.payload.decode("utf-8")
        except UnicodeDecodeError:
            self._drops.drop(delivery.key, "not UTF-8 text")
            return
        if client.inbox.qsize() >= INBOX_MESSAGES - 1:  # room kept for the closing mark
            self._drops.drop(delivery.key, "the page sends faster than the node handles")
            return
        client.inbox.put_nowait(text)

    def expire(self, now_s: float) -> None:
        """Close the clients silent for longer than `idle_s`."""
        for client_id, client in list(self._clients.items()):
            if now_s - client.seen_s > self._idle_s:
                log.info("page client %s silent for %g s: closed", client_id, self._idle_s)
                self.close(client_id)

    def close_all(self) -> None:
        for client_id in list(self._clients):
            self.close(client_id)

    def close(self, client_id: str) -> None:
        client = self._clients.pop(client_id, None)
        if client is None:
            return
        self._flight.disconnect(client.session)
        for task in client.tasks:
            task.cancel()

    def _open(self, client_id: str) -> _Client:
        client = _Client(
            self._flight.connect(), asyncio.Queue(maxsize=INBOX_MESSAGES), self._clock.now_s()
        )
        down = self._session.declare_publisher(
            self._keys.page_down(client_id),
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
            express=True,
        )
        loop = asyncio.get_running_loop()
        client.tasks = [
            loop.create_task(self._read(client_id, client)),
            loop.create_task(self._write(client, down)),
        ]
        self._clients[client_id] = client
        return client

    async def _read(self, client_id: str, client: _Client) -> None:
        while True:
            text = await client.inbox.get()
            if text is None:
                self.close(client_id)
                return
            await self._flight.handle_text(client.session, text)
            if client.session.flooding:
                log.warning("page client %s floods: closed", client_id)
                self.close(client_id)
                return

    async def _write(self, client: _Client, down: zenoh.Publisher) -> None:
        try:
            while not client.session.closed:
                for text in await client.session.next_batch():
                    down.put(text)
        finally:
            with contextlib.suppress(zenoh.ZError):
                down.undeclare()
