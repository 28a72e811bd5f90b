"""Asyncio UDP sockets for a Tello: command (8889), state (8890) and video (11111).

A thin adapter: it owns the three sockets and hands every datagram, as it arrives, to
the callbacks it was given. All protocol logic is in `session` and `video`.
"""

from __future__ import annotations

import asyncio
import logging
import socket
from collections.abc import Callable
from dataclasses import dataclass

from sketchpilot.drone.tello.commands import (
    CONTROL_UDP_PORT,
    STATE_UDP_PORT,
    TELLO_HOST,
    VIDEO_UDP_PORT,
)
from sketchpilot.errors import LinkLost

logger = logging.getLogger(__name__)

DatagramHandler = Callable[[bytes], None]

# Video comes in bursts of ~25 datagrams per keyframe; a large receive buffer keeps the
# kernel from dropping some while the event loop is busy decoding.
_VIDEO_RCVBUF_BYTES = 1 << 21


def _check_port(name: str, value: int, *, allow_zero: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    low = 0 if allow_zero else 1
    if not low <= value <= 65535:
        raise ValueError(f"{name} must be in {low}..65535, got {value}")


@dataclass(frozen=True, slots=True)
class TelloAddress:
    """Where the drone is and which local ports receive its state and video.

    state_port/video_port 0 pick free ports; the drone must then be told them with the
    SDK 2.0 ``port`` command (the driver does so), which SDK 1.3 firmware does not know.

    Raises:
        ValueError: a port outside 0..65535 (1..65535 for the drone's command port) or an
            empty host.
    """

    host: str = TELLO_HOST
    command_port: int = CONTROL_UDP_PORT
    state_port: int = STATE_UDP_PORT
    video_port: int = VIDEO_UDP_PORT
    local_host: str = "0.0.0.0"

    def __post_init__(self) -> None:
        if not self.host or not isinstance(self.host, str):
            raise ValueError(f"host must be a host name or address, got {self.host!r}")
        _check_port("command_port", self.command_port, allow_zero=False)
        _check_port("state_port", self.state_port, allow_zero=True)
        _check_port("video_port", self.video_port, allow_zero=True)

    @property
    def standard_ports(self) -> bool:
        """True when state and video go to the SDK's own ports 8890 and 11111."""
        return self.state_port == STATE_UDP_PORT and self.video_port == VIDEO_UDP_PORT


class _Receiver(asyncio.DatagramProtocol):
    def __init__(self, name: str, handler: DatagramHandler) -> None:
        self._name = name
        self._handler = handler

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        self._handler(data)

    def error_received(self, exc: Exception) -> None:
        # ICMP "port unreachable" after a send while the drone is not there yet.
        logger.debug("%s socket: %s", self._name, exc)


class TelloTransport:
    """The three sockets. Build it with `open`; `close` is safe to call twice."""

    def __init__(
        self,
        command: asyncio.DatagramTransport,
        state: asyncio.DatagramTransport,
        video: asyncio.DatagramTransport,
    ) -> None:
        self._command = command
        self._state = state
        self._video = video

    @classmethod
    async def open(
        cls,
        address: TelloAddress,
        *,
        on_reply: DatagramHandler,
        on_state: DatagramHandler,
        on_video: DatagramHandler,
    ) -> TelloTransport:
        """Bind the state and video ports and aim the command socket at the drone.

        Raises:
            LinkLost: a socket cannot be opened (port in use, no such host).
        """
        loop = asyncio.get_running_loop()
        opened: list[asyncio.DatagramTransport] = []
        try:
            for name, port, handler in (
                ("state", address.state_port, on_state),
                ("video", address.video_port, on_video),
            ):
                transport, _ = await loop.create_datagram_endpoint(
                    lambda name=name, handler=handler: _Receiver(name, handler),  # type: ignore[misc]
                    local_addr=(address.local_host, port),
                    family=socket.AF_INET,
                )
                opened.append(transport)
            sock = opened[1].get_extra_info("socket")
            if sock is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _VIDEO_RCVBUF_BYTES)
            command, _ = await loop.create_datagram_endpoint(
                lambda: _Receiver("command", on_reply),
                remote_addr=(address.host, address.command_port),
                family=socket.AF_INET,
            )
            opened.append(command)
        except OSError as exc:
            for transport in opened:
                transport.close()
            raise LinkLost(
                f"cannot open the Tello's UDP sockets ({address.host}:{address.command_port}, "
                f"state port {address.state_port}, video port {address.video_port}): {exc}"
            ) from exc
        return cls(opened[2], opened[0], opened[1])

    @property
    def state_port(self) -> int:
        """The local port the state arrives on (the real one when 0 was asked for)."""
        return int(self._state.get_extra_info("sockname")[1])

    @property
    def video_port(self) -> int:
        return int(self._video.get_extra_info("sockname")[1])

    def send(self, datagram: bytes) -> None:
        """Send one datagram to the drone's command port."""
        if self._command.is_closing():
            raise LinkLost("the Tello transport is closed")
        self._command.sendto(datagram)

    def close(self) -> None:
        for transport in (self._command, self._state, self._video):
            transport.close()
