"""The asyncio transports on loopback, against plain sockets (no simulator)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.drone.ardrone.pave import PaveFrame
from sketchpilot.drone.ardrone.transport import DatagramLink, VideoStream

# Real AR.Drone captures (provenance and expected values in their SOURCE.md) are read
# from the shared folder beside the project, not copied into it.
FIXTURES = Path(__file__).resolve().parents[3].parent / "shared" / "fixtures" / "ardrone"
if not FIXTURES.is_dir():
    pytest.skip(f"the AR.Drone captures are not at {FIXTURES}", allow_module_level=True)


def test_the_video_stream_reads_frames_across_reads_and_reconnects_after_a_drop() -> None:
    data = (FIXTURES / "pave.bin").read_bytes()

    async def scenario() -> tuple[list[PaveFrame], int]:
        served = 0

        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            nonlocal served
            served += 1
            for i in range(0, len(data), 1500):  # TCP segments never line up with frames
                writer.write(data[i : i + 1500])
                await writer.drain()
            writer.close()  # the drone's video server drops us

        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        frames: list[PaveFrame] = []
        stream = VideoStream("127.0.0.1", port, frames.append, clock=WallClock(), retry_s=0.05)
        stream.start()
        for _ in range(200):
            if len(frames) >= 40:
                break
            await asyncio.sleep(0.02)
        await stream.stop()
        server.close()
        await server.wait_closed()
        return frames, stream.connections

    frames, connections = asyncio.run(scenario())
    assert connections >= 2
    assert len(frames) >= 40
    assert [f.header.frame_number for f in frames[:20]] == [17368, *range(17563, 17582)]
    assert frames[20].header.frame_number == 17368  # the second connection starts again


def test_a_datagram_link_sends_to_its_port_and_hands_back_replies() -> None:
    async def scenario() -> tuple[bytes, list[bytes]]:
        loop = asyncio.get_running_loop()
        received: asyncio.Future[bytes] = loop.create_future()

        class Echo(asyncio.DatagramProtocol):
            def connection_made(self, transport: asyncio.BaseTransport) -> None:
                self.transport = transport

            def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
                received.set_result(data)
                self.transport.sendto(b"reply:" + data, addr)  # type: ignore[attr-defined]

        server, _ = await loop.create_datagram_endpoint(Echo, local_addr=("127.0.0.1", 0))
        port = server.get_extra_info("sockname")[1]
        replies: list[bytes] = []
        link = await DatagramLink.open("127.0.0.1", port, replies.append)
        link.send(b"\x01\x00\x00\x00")
        got = await asyncio.wait_for(received, 2.0)
        for _ in range(100):
            if replies:
                break
            await asyncio.sleep(0.01)
        link.close()
        link.send(b"after close")  # ignored, not an error
        server.close()
        return got, replies

    got, replies = asyncio.run(scenario())
    assert got == b"\x01\x00\x00\x00"
    assert replies == [b"reply:\x01\x00\x00\x00"]


def test_a_silent_video_stream_is_reopened() -> None:
    data = (FIXTURES / "1-frame.pave").read_bytes()

    async def scenario() -> tuple[int, int]:
        handlers: list[asyncio.Task[None]] = []

        async def serve(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            handlers.append(asyncio.current_task())  # type: ignore[arg-type]
            try:
                writer.write(data)  # one frame, then silence with the connection open
                await writer.drain()
                await reader.read()  # until the client hangs up
            finally:
                writer.close()

        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        frames: list[PaveFrame] = []
        stream = VideoStream(
            "127.0.0.1", port, frames.append, clock=WallClock(), retry_s=0.05, stall_s=0.2
        )
        stream.start()
        for _ in range(100):
            if len(frames) >= 2:
                break
            await asyncio.sleep(0.02)
        await stream.stop()
        await asyncio.wait_for(asyncio.gather(*handlers), 2.0)
        server.close()
        await server.wait_closed()
        return len(frames), stream.connections

    frames, connections = asyncio.run(scenario())
    assert frames >= 2 and connections >= 2


def test_the_video_stream_stops_when_stopped_as_data_arrives() -> None:
    """stop() ends the stream however its cancel meets the data: a read finishing at
    the moment of the cancel must not swallow it (Python 3.11's wait_for does, and a
    stream that never stops hangs the driver's close())."""

    async def scenario() -> int:
        async def flood(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
            try:
                while True:
                    writer.write(b"\x00" * 64)  # not PaVE: skipped, but always data
                    await writer.drain()
                    await asyncio.sleep(0)
            except OSError:
                pass
            finally:
                writer.close()

        server = await asyncio.start_server(flood, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        stopped = 0
        for cycle in range(200):
            stream = VideoStream("127.0.0.1", port, lambda frame: None, clock=WallClock())
            stream.start()
            for _ in range(3 + cycle % 7):  # the cancel lands at varying points of a read
                await asyncio.sleep(0)
            stopping = asyncio.ensure_future(stream.stop())
            done, _ = await asyncio.wait({stopping}, timeout=2.0)
            if not done:
                break
            stopped += 1
        server.close()
        return stopped

    assert asyncio.run(scenario()) == 200
