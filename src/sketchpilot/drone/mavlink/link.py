"""MAVLink connection URLs and the UDP socket behind one.

`udpin://HOST:PORT` listens on HOST:PORT and answers whoever the vehicle sends from
(PX4 SITL's offboard link sends to 14540; MAVSDK names it the same way);
`udpout://HOST:PORT` (or `udp://`) sends to HOST:PORT from a free local port.
"""

from __future__ import annotations

import asyncio
import ipaddress
import logging
from collections.abc import Callable
from dataclasses import dataclass

from sketchpilot.errors import LinkLost

_log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class LinkUrl:
    """A parsed URL: listen on (host, port), or send to it."""

    listen: bool
    host: str
    port: int


def parse_url(url: str) -> LinkUrl:
    """Parse `udpin://HOST:PORT`, `udpout://HOST:PORT` or `udp://HOST:PORT`.

    Raises:
        ValueError: another scheme, a missing or bad host, or a port outside 1..65535.
    """
    if not isinstance(url, str):
        raise ValueError(f"a MAVLink URL must be text, got {url!r}")
    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in ("udpin", "udpout", "udp"):
        raise ValueError(
            f"unsupported MAVLink URL {url!r}: use udpin://HOST:PORT (listen, e.g. "
            "udpin://0.0.0.0:14540) or udpout://HOST:PORT (send to a vehicle)"
        )
    host, colon, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port_text.isdigit():
        raise ValueError(f"MAVLink URL {url!r} needs a host and a port, like {scheme}://HOST:PORT")
    port = int(port_text)
    listen = scheme == "udpin"
    if not 1 <= port <= 65535:
        raise ValueError(f"MAVLink URL {url!r}: the port must be in 1..65535")
    if host != "localhost":
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise ValueError(f"MAVLink URL {url!r}: {host!r} is not an IP address") from None
    return LinkUrl(listen, host, port)


def local_address_for(remote_host: str) -> str:
    """Where to listen for a vehicle's video when we send to it at `remote_host`:
    loopback for a vehicle on this computer, every address otherwise."""
    try:
        loopback = remote_host == "localhost" or ipaddress.ip_address(remote_host).is_loopback
    except ValueError:
        loopback = False
    return "127.0.0.1" if loopback else "0.0.0.0"


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Callable[[bytes, tuple[str, int]], None]) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: tuple[str | object, ...]) -> None:
        self._on_datagram(data, (str(addr[0]), int(str(addr[1]))))

    def error_received(self, exc: Exception) -> None:
        # "Port unreachable" while nothing listens yet: the heartbeat timeout decides.
        _log.debug("MAVLink UDP error: %s", exc)


class DatagramEndpoint:
    """One UDP socket: `send(data)` to `remote` (None: nobody to send to yet)."""

    def __init__(self, transport: asyncio.DatagramTransport, remote: tuple[str, int] | None):
        self._transport = transport
        self.remote = remote

    @classmethod
    async def open(
        cls, url: LinkUrl, on_datagram: Callable[[bytes, tuple[str, int]], None]
    ) -> DatagramEndpoint:
        """Bind (udpin) or open towards (udpout) the URL's address.

        Raises:
            LinkLost: the port is taken or the address cannot be used.
        """
        loop = asyncio.get_running_loop()
        try:
            if url.listen:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _Protocol(on_datagram), local_addr=(url.host, url.port)
                )
                return cls(transport, None)
            transport, _ = await loop.create_datagram_endpoint(
                lambda: _Protocol(on_datagram), local_addr=("0.0.0.0", 0)
            )
            return cls(transport, (url.host, url.port))
        except OSError as exc:
            what = "listen on" if url.listen else "open UDP to"
            raise LinkLost(f"cannot {what} {url.host}:{url.port}: {exc.strerror or exc}") from exc

    def send(self, data: bytes) -> None:
        if self.remote is not None and not self._transport.is_closing():
            self._transport.sendto(data, self.remote)

    @property
    def local_port(self) -> int:
        return int(self._transport.get_extra_info("sockname")[1])

    def close(self) -> None:
        self._transport.close()
