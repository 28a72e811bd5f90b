"""The relays on real loopback sockets: what goes through, what comes back, and when."""

from __future__ import annotations

import asyncio
import socket
import time
from typing import cast

from sketchpilot.clock import WallClock
from sketchpilot.netfault import (
    FaultProfile,
    FaultyLink,
    LinkFaults,
    open_tello_link,
    steer_port_command,
)


class Echo(asyncio.DatagramProtocol):
    """A drone stand-in that answers each datagram to its sender."""

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.DatagramTransport, transport)

    def datagram_received(self, data: bytes, addr: tuple[str | object, ...]) -> None:
        self.transport.sendto(b"re:" + data, addr)


def client_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    return sock


async def receive_all(sock: socket.socket, for_s: float) -> list[bytes]:
    got: list[bytes] = []
    end = time.monotonic() + for_s
    while time.monotonic() < end:
        try:
            got.append(sock.recv(4096))
        except BlockingIOError:
            await asyncio.sleep(0.005)
    return got


def test_udp_through_a_lossy_relay_comes_back_to_its_sender_and_blackouts_silence_it() -> None:
    async def main() -> None:
        loop = asyncio.get_running_loop()
        echo, _ = await loop.create_datagram_endpoint(Echo, local_addr=("127.0.0.1", 0))
        target = echo.get_extra_info("sockname")[:2]
        clock = WallClock()
        faults = LinkFaults.wifi(loss=0.2, delay_s=0.04, jitter_s=0.02)
        async with FaultyLink(faults, clock=clock, seed=5) as link:
            relay = link.udp(target)
            sock = client_socket()
            try:
                sent_s = time.monotonic()
                for i in range(200):
                    sock.sendto(b"%d" % i, ("127.0.0.1", relay.port))
                first = await receive_all(sock, 0.05)
                replies = first + await receive_all(sock, 0.4)
                # Each way loses about 20%: about 64% of round trips complete.
                assert 100 < len(replies) < 160
                assert all(r.startswith(b"re:") for r in replies)
                assert not first or time.monotonic() - sent_s >= 0.04  # 2 x 20 ms at least
                numbers = [int(r[3:]) for r in replies]
                assert numbers != sorted(numbers)  # jitter reorders
                assert link.counts("up").dropped + link.counts("up").delivered == 200
                link.black_out(0.5)
                for _ in range(20):
                    sock.sendto(b"x", ("127.0.0.1", relay.port))
                assert await receive_all(sock, 0.3) == []
                assert link.counts("up").blacked_out == 20
                await asyncio.sleep(0.25)
                link.set_faults(LinkFaults())
                sock.sendto(b"back", ("127.0.0.1", relay.port))
                assert await receive_all(sock, 0.2) == [b"re:back"]
            finally:
                sock.close()
        echo.close()

    asyncio.run(main())


def test_tcp_through_a_lossy_relay_keeps_every_byte_in_order() -> None:
    async def main() -> None:
        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            for i in range(300):
                writer.write(i.to_bytes(2, "big") * 500)
                await writer.drain()
            writer.close()

        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        target = server.sockets[0].getsockname()[:2]
        profile = FaultProfile(loss=0.4, delay_s=0.01, jitter_s=0.01, tcp_retransmit_s=0.02)
        async with FaultyLink(LinkFaults.symmetric(profile), clock=WallClock(), seed=2) as link:
            relay = await link.tcp(target)
            reader, writer = await asyncio.open_connection("127.0.0.1", relay.port)
            data = await asyncio.wait_for(reader.read(-1), 20.0)
            writer.close()
            assert data == b"".join(i.to_bytes(2, "big") * 500 for i in range(300))
            assert link.counts("down").dropped > 0
        server.close()

    asyncio.run(main())


class FakeTello(asyncio.DatagramProtocol):
    """Answers ok to its client and sends its state to the client's host at `state_port`
    (changed by ``port``), from its command socket, as a Tello does."""

    def __init__(self, state_port: int) -> None:
        self.state_port = state_port
        self.heard: list[bytes] = []

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.DatagramTransport, transport)

    def datagram_received(self, data: bytes, addr: tuple[str | object, ...]) -> None:
        self.heard.append(data)
        if data.startswith(b"port "):
            self.state_port = int(data.split()[1])
        self.transport.sendto(b"ok", addr)
        self.transport.sendto(b"h:42;", (str(addr[0]), self.state_port))


def test_a_tello_link_carries_commands_and_steers_the_state_through_the_port_command() -> None:
    async def main() -> None:
        loop = asyncio.get_running_loop()
        state_at_first, state_asked = client_socket(), client_socket()
        link = await open_tello_link(
            LinkFaults(), clock=WallClock(), client_state_port=state_at_first.getsockname()[1]
        )
        tello = FakeTello(link.state_port)  # the drone sends to the link
        drone, _ = await loop.create_datagram_endpoint(lambda: tello, local_addr=("127.0.0.1", 0))
        command_port = link.relay_commands(drone.get_extra_info("sockname")[:2])
        commands = client_socket()
        try:
            commands.sendto(b"command", ("127.0.0.1", command_port))
            assert await receive_all(commands, 0.2) == [b"ok"]
            assert await receive_all(state_at_first, 0.05) == [b"h:42;"]
            asked = state_asked.getsockname()[1]
            commands.sendto(b"port %d 11111" % asked, ("127.0.0.1", command_port))
            assert await receive_all(commands, 0.2) == [b"ok"]
            # The drone was told the link's ports; the state follows to the asked one.
            assert tello.heard[-1] == b"port %d %d" % (link.state_port, link.video_port)
            assert await receive_all(state_asked, 0.05) == [b"h:42;"]
            assert await receive_all(state_at_first, 0.05) == []
            link.black_out(0.2)
            drone.sendto(b"h:43;", ("127.0.0.1", link.state_port))
            assert await receive_all(state_asked, 0.25) == []  # the state is blacked out too
            drone.sendto(b"h:44;", ("127.0.0.1", link.state_port))
            assert await receive_all(state_asked, 0.2) == [b"h:44;"]
        finally:
            for sock in (commands, state_at_first, state_asked):
                sock.close()
            drone.close()
            await link.close()

    asyncio.run(main())


def test_only_a_well_formed_port_command_is_steered() -> None:
    assert steer_port_command(b"port 9000 9001\r\n", 1, 2) == (b"port 1 2", (9000, 9001))
    for data in (b"port 0 9001", b"port 9000", b"port a b", b"rc 0 0 0 0", b"\xff\xfe"):
        assert steer_port_command(data, 1, 2) == (data, None)
