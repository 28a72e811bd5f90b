"""The relays on real loopback sockets: what goes through, what comes back, and when."""

from __future__ import annotations

import asyncio
import socket
import time
from typing import cast

from sketchpilot.clock import WallClock
from sketchpilot.netfault import FaultProfile, FaultyLink, LinkFaults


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
