"""The camera's RTP/H.264 stream, decoded with PyAV into BGR images.

`RtpVideoDecoder` is pure apart from the decoder: RTP packets in, (image, RTP
timestamp) out. `RtpVideoReceiver` binds the UDP port the camera's
VIDEO_STREAM_INFORMATION names and feeds the decoder from the event loop.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable

import av
import numpy as np
import numpy.typing as npt

from sketchpilot.drone.mavlink.rtp import RtpDepacketizer
from sketchpilot.errors import LinkLost

_log = logging.getLogger(__name__)

_NAL_IDR = 5
_NAL_SPS = 7


class RtpVideoDecoder:
    """RTP packets to BGR images. Waits for a picture with SPS (an IDR frame) before
    decoding; an undecodable picture is dropped, counted in `errors`, and decoding waits
    for the next IDR frame. Never raises on packet content."""

    def __init__(self) -> None:
        self.depacketizer = RtpDepacketizer()
        self._codec = av.CodecContext.create("h264", "r")
        self._codec.thread_type = "SLICE"  # frame threads would hold pictures back
        self._synced = False
        self.errors = 0
        self.decoded = 0
        self.decode_cpu_s = 0.0  # CPU time of this thread in decoding (for the benchmark)

    def feed(self, packet: bytes) -> list[tuple[npt.NDArray[np.uint8], int]]:
        out: list[tuple[npt.NDArray[np.uint8], int]] = []
        for unit in self.depacketizer.feed(packet):
            if not self._synced:
                if not _starts_stream(unit.payload):
                    continue
                self._synced = True
            start = time.thread_time()
            try:
                for frame in self._codec.decode(av.Packet(unit.payload)):
                    image = np.ascontiguousarray(frame.to_ndarray(format="bgr24"), np.uint8)
                    out.append((image, unit.timestamp))
            except (av.FFmpegError, ValueError) as exc:
                self.errors += 1
                self._synced = False
                _log.debug("dropped an undecodable picture: %s", exc)
            finally:
                self.decode_cpu_s += time.thread_time() - start
        self.decoded += len(out)
        return out


def _starts_stream(payload: bytes) -> bool:
    kinds = {
        payload[i + 4] & 0x1F for i in range(len(payload) - 4) if payload[i : i + 4] == b"\0\0\0\1"
    }
    return _NAL_SPS in kinds or _NAL_IDR in kinds


class _Packets(asyncio.DatagramProtocol):
    def __init__(self, on_packet: Callable[[bytes], None]) -> None:
        self._on_packet = on_packet

    def datagram_received(self, data: bytes, addr: tuple[str | object, ...]) -> None:
        self._on_packet(data)

    def error_received(self, exc: Exception) -> None:
        _log.debug("video UDP error: %s", exc)


class RtpVideoReceiver:
    """Listens on (host, port) for the camera's RTP packets and hands each to `on_packet`."""

    def __init__(self, transport: asyncio.DatagramTransport) -> None:
        self._transport = transport

    @classmethod
    async def open(
        cls, host: str, port: int, on_packet: Callable[[bytes], None]
    ) -> RtpVideoReceiver:
        """Bind the port.

        Raises:
            LinkLost: the port is taken or the address cannot be bound.
        """
        loop = asyncio.get_running_loop()
        try:
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _Packets(on_packet), local_addr=(host, port)
            )
        except OSError as exc:
            raise LinkLost(
                f"cannot listen for the camera's video on UDP {host}:{port}: {exc.strerror or exc}"
            ) from exc
        return cls(transport)

    def close(self) -> None:
        self._transport.close()
