"""Thin asyncio transports for the AR.Drone: UDP datagrams and the TCP video stream.

They move bytes and nothing else: the session decides what to send and when, the PaVE
parser frames the video. Each takes its host and port as arguments; nothing is
module-level.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable

from sketchpilot.clock import Clock
from sketchpilot.drone.ardrone.pave import PaveFrame, PaveParser
from sketchpilot.errors import LinkLost

_log = logging.getLogger(__name__)

_READ_BYTES = 65536


class _DatagramProtocol(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[bytes], None] | None) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: tuple[str | object, ...]) -> None:
        if self._on_datagram is not None:
            self._on_datagram(data)

    def error_received(self, exc: Exception) -> None:
        # ICMP "port unreachable" while the drone is not there yet: the session's
        # timeouts decide what that means.
        _log.debug("UDP error: %s", exc)


class DatagramLink:
    """A UDP socket connected to one remote port: `send(data)`, and a receive callback."""

    def __init__(self, transport: asyncio.DatagramTransport) -> None:
        self._transport = transport

    @classmethod
    async def open(
        cls, host: str, port: int, on_datagram: Callable[[bytes], None] | None = None
    ) -> DatagramLink:
        """Open a socket on an ephemeral local port, connected to host:port.

        Raises:
            LinkLost: the address cannot be resolved or the socket cannot be opened.
        """
        loop = asyncio.get_running_loop()
        try:
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _DatagramProtocol(on_datagram), remote_addr=(host, port)
            )
        except OSError as exc:
            raise LinkLost(f"cannot open UDP to {host}:{port}: {exc}") from exc
        return cls(transport)

    def send(self, data: bytes) -> None:
        if not self._transport.is_closing():
            self._transport.sendto(data)

    def close(self) -> None:
        self._transport.close()


class VideoStream:
    """Reads the PaVE stream from TCP host:port and hands each frame to `on_frame`.

    It reconnects (every `retry_s`) while it runs: the drone's video server may start
    after its navdata, and a broken stream, or one silent for `stall_s`, is reopened
    (node-ar-drone does the same after 1 s). `stop()` ends it.
    """

    def __init__(
        self,
        host: str,
        port: int,
        on_frame: Callable[[PaveFrame], None],
        *,
        clock: Clock,
        retry_s: float = 0.5,
        stall_s: float = 2.0,
    ) -> None:
        if not retry_s > 0 or not stall_s > 0:
            raise ValueError("retry_s and stall_s must be positive")
        self._host = host
        self._port = port
        self._on_frame = on_frame
        self._clock = clock
        self._retry_s = retry_s
        self._stall_s = stall_s
        self._task: asyncio.Task[None] | None = None
        self.connections = 0
        self.bytes_skipped = 0

    def start(self) -> None:
        if self._task is None:
            self._task = asyncio.get_running_loop().create_task(self._run())

    async def stop(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    async def _run(self) -> None:
        while True:
            try:
                reader, writer = await asyncio.open_connection(self._host, self._port)
            except OSError as exc:
                _log.debug("video %s:%d not open yet: %s", self._host, self._port, exc)
                await self._clock.sleep(self._retry_s)
                continue
            self.connections += 1
            parser = PaveParser()
            try:
                while True:
                    # A transport-level timeout: the socket, not the protocol, is silent.
                    # asyncio.timeout, not wait_for: on Python 3.11 wait_for returns the
                    # read's data instead of raising when stop()'s cancel comes as the
                    # data arrives, and the stream then never stops (close() hangs).
                    async with asyncio.timeout(self._stall_s):
                        data = await reader.read(_READ_BYTES)
                    if not data:
                        break
                    for frame in parser.feed(data):
                        self._on_frame(frame)
            except TimeoutError:
                _log.info(
                    "video from %s:%d silent for %g s: reconnecting",
                    self._host,
                    self._port,
                    self._stall_s,
                )
            except OSError as exc:
                _log.info("video stream from %s:%d broke: %s", self._host, self._port, exc)
            finally:
                self.bytes_skipped += parser.bytes_skipped
                writer.close()
                with contextlib.suppress(OSError):
                    await writer.wait_closed()
            await self._clock.sleep(self._retry_s)
