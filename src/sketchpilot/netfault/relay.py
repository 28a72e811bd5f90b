"""Userspace UDP and TCP relays that put a `FaultModel` between a client and a drone.

The kernel's own tools for this (netem, iptables) need privileges a test does not have;
a relay needs none. Each relay listens on 127.0.0.1 and forwards to a target:

- `UdpRelay` works like a NAT: each client address gets its own socket towards the
  target, and what the target sends back to that socket goes back to that client. So
  a drone that answers "whoever wrote to me" (AR.Drone navdata, Tello replies) answers
  through the relay.
- `TcpRelay` accepts connections and opens one to the target for each; bytes keep
  their order (TCP's), a "lost" chunk only comes late, and a blackout holds the stream.
- `FaultyLink` groups the relays of one drone link: one blackout for all of them, one
  fault model per direction per relay, counts for figures.

Delivery is scheduled on the event loop; times come from the injected clock.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import socket
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sketchpilot.clock import Clock
from sketchpilot.netfault.faults import Blackout, FaultCounts, FaultModel, FaultProfile, LinkFaults

_log = logging.getLogger(__name__)

_READ_BYTES = 65536
Address = tuple[str, int]
# What a relay may do to a client's datagram before it goes on (see `UdpRelay`).
Rewrite = Callable[[bytes, Address], bytes]


def _schedule(clock: Clock, at_s: float, send: Callable[[], None]) -> None:
    loop = asyncio.get_running_loop()
    delay_s = at_s - clock.now_s()
    if delay_s <= 0:
        send()
    else:
        loop.call_later(delay_s, send)


def _udp_socket(host: str, port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    sock.setblocking(False)
    return sock


def _send(sock: socket.socket, data: bytes, addr: Address | None = None) -> None:
    # A full buffer or a closed port drops the datagram, as a radio would.
    with contextlib.suppress(OSError):
        if addr is None:
            sock.send(data)
        else:
            sock.sendto(data, addr)


class UdpRelay:
    """UDP from clients on 127.0.0.1:`port` to `target`, and back (see the module)."""

    def __init__(
        self,
        target: Address,
        *,
        forward: FaultModel,
        backward: FaultModel,
        clock: Clock,
        host: str = "127.0.0.1",
        port: int = 0,
        rewrite: Rewrite | None = None,
    ) -> None:
        self.target = target
        self.forward, self.backward = forward, backward
        self._clock = clock
        self._rewrite = rewrite
        self._sock = _udp_socket(host, port)
        self._upstream: dict[Address, socket.socket] = {}
        self._closed = False
        asyncio.get_running_loop().add_reader(self._sock.fileno(), self._on_client)

    @property
    def port(self) -> int:
        return int(self._sock.getsockname()[1])

    def retarget(self, target: Address) -> None:
        """Forward to `target` from now on (new upstream sockets; the old ones close)."""
        if target == self.target:
            return
        self.target = target
        self._close_upstreams()

    def _on_client(self) -> None:
        while not self._closed:
            try:
                data, raw_addr = self._sock.recvfrom(_READ_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                continue
            addr = (str(raw_addr[0]), int(raw_addr[1]))
            if self._rewrite is not None:
                data = self._rewrite(data, addr)
            upstream = self._upstream.get(addr) or self._open_upstream(addr)
            for at_s in self.forward.plan(self._clock.now_s()):
                self.forward.counts.bytes_delivered += len(data)
                _schedule(self._clock, at_s, functools.partial(self._out, upstream, data))

    def _open_upstream(self, client: Address) -> socket.socket:
        upstream = _udp_socket("127.0.0.1", 0)
        upstream.connect(self.target)
        self._upstream[client] = upstream
        asyncio.get_running_loop().add_reader(
            upstream.fileno(), lambda: self._on_target(upstream, client)
        )
        return upstream

    def _on_target(self, upstream: socket.socket, client: Address) -> None:
        while not self._closed:
            try:
                data = upstream.recv(_READ_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                # ICMP "port unreachable" from a target that is not up: try again later.
                continue
            for at_s in self.backward.plan(self._clock.now_s()):
                self.backward.counts.bytes_delivered += len(data)
                _schedule(self._clock, at_s, functools.partial(self._back, data, client))

    def _out(self, upstream: socket.socket, data: bytes) -> None:
        if not self._closed:
            _send(upstream, data)

    def _back(self, data: bytes, client: Address) -> None:
        if not self._closed:
            _send(self._sock, data, client)

    def _close_upstreams(self) -> None:
        loop = asyncio.get_running_loop()
        for sock in self._upstream.values():
            loop.remove_reader(sock.fileno())
            sock.close()
        self._upstream.clear()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._close_upstreams()
        asyncio.get_running_loop().remove_reader(self._sock.fileno())
        self._sock.close()


class TcpRelay:
    """TCP from 127.0.0.1:`port` to `target`, one upstream connection per client."""

    def __init__(
        self, target: Address, *, forward: FaultModel, backward: FaultModel, clock: Clock
    ) -> None:
        self.target = target
        self.forward, self.backward = forward, backward
        self._clock = clock
        self._server: asyncio.Server | None = None
        self._tasks: set[asyncio.Task[None]] = set()
        self.connections = 0

    async def start(self, host: str = "127.0.0.1", port: int = 0) -> None:
        """Listen. Raises OSError when the port is taken."""
        self._server = await asyncio.start_server(self._on_client, host, port)

    @property
    def port(self) -> int:
        assert self._server is not None, "start() first"
        return int(self._server.sockets[0].getsockname()[1])

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_reader, up_writer = await asyncio.open_connection(*self.target)
        except OSError:
            writer.close()
            return
        self.connections += 1
        pumps = [
            asyncio.ensure_future(self._pump(reader, up_writer, self.forward)),
            asyncio.ensure_future(self._pump(up_reader, writer, self.backward)),
        ]
        for task in pumps:
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)
        try:
            await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in pumps:
                task.cancel()
            for w in (writer, up_writer):
                w.close()

    async def _pump(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter, model: FaultModel
    ) -> None:
        queue: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()

        async def deliver() -> None:
            while True:
                at_s, data = await queue.get()
                await self._clock.sleep_until(at_s)
                writer.write(data)
                model.counts.bytes_delivered += len(data)
                await writer.drain()

        sender = asyncio.ensure_future(deliver())
        try:
            while True:
                data = await reader.read(_READ_BYTES)
                if not data:
                    # Let what is in flight arrive, then hang up.
                    while not queue.empty() and not sender.done():
                        await asyncio.sleep(0.01)
                    return
                queue.put_nowait((model.plan_stream(self._clock.now_s()), data))
        except OSError:
            return
        finally:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, OSError):
                await sender

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
            self._server = None
        for task in list(self._tasks):
            task.cancel()
        for task in list(self._tasks):
            with contextlib.suppress(asyncio.CancelledError, OSError):
                await task


@dataclass(slots=True)
class _Relays:
    udp: list[UdpRelay] = field(default_factory=list)
    tcp: list[TcpRelay] = field(default_factory=list)


class FaultyLink:
    """The relays of one client-drone link, with one blackout and a seeded generator.

    `faults.up` applies to client-to-drone traffic, `faults.down` to drone-to-client.
    """

    def __init__(self, faults: LinkFaults, *, clock: Clock, seed: int = 0) -> None:
        self.faults = faults
        self._clock = clock
        self._rng = np.random.default_rng(seed)
        self.blackout = Blackout()
        self._relays = _Relays()
        self._models: list[tuple[str, FaultModel]] = []

    def _model(self, direction: str) -> FaultModel:
        profile = self.faults.up if direction == "up" else self.faults.down
        # Each model draws from its own stream, spawned from the link's seed.
        model = FaultModel(profile, self._rng.spawn(1)[0], self.blackout)
        self._models.append((direction, model))
        return model

    def udp(
        self,
        target: Address,
        *,
        port: int = 0,
        towards_drone: bool = True,
        rewrite: Rewrite | None = None,
    ) -> UdpRelay:
        """A UDP relay to `target`. towards_drone: the listening side is the client (AT
        commands, navdata wakes); False for a drone that sends to a client's fixed port
        (Tello state and video): the listening side is then the drone. rewrite: applied
        to each datagram from the listening side before the faults.

        Raises:
            OSError: the port is taken.
        """
        first, second = ("up", "down") if towards_drone else ("down", "up")
        relay = UdpRelay(
            target,
            forward=self._model(first),
            backward=self._model(second),
            clock=self._clock,
            port=port,
            rewrite=rewrite,
        )
        self._relays.udp.append(relay)
        return relay

    async def tcp(self, target: Address, *, port: int = 0) -> TcpRelay:
        """A TCP relay to `target` (the drone's server). Raises OSError: port taken."""
        relay = TcpRelay(
            target, forward=self._model("up"), backward=self._model("down"), clock=self._clock
        )
        try:
            await relay.start(port=port)
        except OSError:
            # Its models stay counted but never see traffic.
            raise
        self._relays.tcp.append(relay)
        return relay

    def set_faults(self, faults: LinkFaults) -> None:
        """Change every relay's faults from now on."""
        self.faults = faults
        for direction, model in self._models:
            model.set_profile(faults.up if direction == "up" else faults.down)

    def black_out(self, duration_s: float) -> None:
        """Silence every direction for `duration_s` from now."""
        self.blackout.start(self._clock.now_s(), duration_s)

    def counts(self, direction: str) -> FaultCounts:
        """The summed counts of one direction ("up" or "down")."""
        total = FaultCounts()
        for d, model in self._models:
            if d == direction:
                for name in FaultCounts.__dataclass_fields__:
                    setattr(total, name, getattr(total, name) + getattr(model.counts, name))
        return total

    async def close(self) -> None:
        for udp in self._relays.udp:
            udp.close()
        for tcp in self._relays.tcp:
            await tcp.close()
        self._relays = _Relays()

    async def __aenter__(self) -> FaultyLink:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


__all__ = ["FaultProfile", "FaultyLink", "LinkFaults", "TcpRelay", "UdpRelay"]
