"""Access control: the token, its cookie, and the Origin check on WebSocket upgrades.

Every route but `/healthz` needs the token, given in one of three ways:

- `?token=T` in the URL (the link `sketchpilot serve` prints): sets a cookie, so that
  the page's own requests (scripts, video, WebSocket) carry it from then on;
- the `sketchpilot_token` cookie;
- an `Authorization: Bearer T` header (for scripts).

Tokens are compared in constant time. A request without a valid token gets 401 and
nothing else. A WebSocket upgrade whose `Origin` header names another site is refused
with 403, so that a page elsewhere cannot fly the drone through the user's browser
(the cookie alone would let it: browsers send cookies with cross-site WebSocket
upgrades).

The `Host` header is checked too (as Django's ALLOWED_HOSTS and Jupyter's local-host
check do), so that a page served under a name that an attacker re-points at this
computer (DNS rebinding) is refused with 403 even before its Origin is compared. Allowed
host names: the address the server listens on; for a loopback address also
`localhost` and the loopback addresses; for every address (0.0.0.0 or ::) any IP
address (an address cannot be re-pointed), `localhost` and this computer's own names;
and always the hosts of the extra origins (`--allow-origin`).
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from urllib.parse import urlsplit

from aiohttp import web

COOKIE_NAME = "sketchpilot_token"
OPEN_PATHS = frozenset({"/healthz"})
MIN_TOKEN_CHARS = 8

Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


def new_token() -> str:
    """A fresh random token (32 URL-safe characters)."""
    return secrets.token_urlsafe(24)


@dataclass(frozen=True, slots=True)
class Auth:
    """token: the secret. extra_origins: further Origins allowed to open the WebSocket
    (scheme://host[:port]); the server's own origin is always allowed. listen_host: the
    address (or name) the server listens on. machine_names: this computer's own host
    names, allowed when it listens on every address.
    """

    token: str
    extra_origins: frozenset[str] = frozenset()
    listen_host: str = "127.0.0.1"
    machine_names: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        if len(self.token) < MIN_TOKEN_CHARS or not self.token.isprintable():
            raise ValueError(
                f"the access token must be at least {MIN_TOKEN_CHARS} printable characters"
            )
        if any(c.isspace() or c in ";,\"'\\" for c in self.token):
            raise ValueError("the access token must not contain spaces, quotes, ; or ,")
        for origin in self.extra_origins:
            try:
                ok = bool(urlsplit(origin).hostname)
            except ValueError:
                ok = False
            if not ok:
                raise ValueError(f"an allowed origin looks like http://host:port, not {origin!r}")

    def matches(self, candidate: str | None) -> bool:
        """Constant-time comparison of `candidate` with the token."""
        if candidate is None:
            return False
        return hmac.compare_digest(candidate.encode(), self.token.encode())

    def request_token(self, request: web.Request) -> tuple[bool, bool]:
        """(authorised, came from the URL) for this request."""
        if self.matches(request.query.get("token")):
            return True, True
        if self.matches(request.cookies.get(COOKIE_NAME)):
            return True, False
        header = request.headers.get("Authorization", "")
        scheme, _, value = header.partition(" ")
        return scheme.lower() == "bearer" and self.matches(value.strip()), False

    def host_allowed(self, host: str | None) -> bool:
        """True when a `Host` header value (host[:port]) names this server (see above)."""
        if host is None:
            return True  # HTTP/1.0, not a browser: a rebinding page always sends Host
        try:
            name = (urlsplit(f"//{host}").hostname or "").rstrip(".")
        except ValueError:  # such as an unclosed "[" of an IPv6 address
            return False
        if not name:
            return False
        if name in {(urlsplit(o).hostname or "") for o in self.extra_origins}:
            return True
        listen = self.listen_host.strip("[]").lower()
        if name == listen:
            return True
        address = _address(name)
        if listen in ("", "0.0.0.0", "::"):
            names = {"localhost", *(n.lower() for n in self.machine_names)}
            return address is not None or name in names
        listen_address = _address(listen)
        if listen == "localhost" or (listen_address is not None and listen_address.is_loopback):
            return name == "localhost" or (address is not None and address.is_loopback)
        return False

    def origin_allowed(self, request: web.Request) -> bool:
        """True when the request has no Origin (not a browser) or its own site's Origin."""
        origin = request.headers.get("Origin")
        if origin is None:
            return True
        if origin in self.extra_origins:
            return True
        parts = urlsplit(origin)
        return parts.scheme in ("http", "https") and parts.netloc == request.host

    @web.middleware
    async def middleware(self, request: web.Request, handler: Handler) -> web.StreamResponse:
        if request.path in OPEN_PATHS:
            return await handler(request)
        if not self.host_allowed(request.headers.get("Host")):
            return web.Response(
                status=403,
                text="403: this sketchpilot server does not answer to that host name: open "
                "it by its address, or start it with --allow-origin for that name.\n",
            )
        authorised, from_url = self.request_token(request)
        if not authorised:
            return web.Response(
                status=401,
                text="401: this sketchpilot server needs its access token: open the link "
                "that `sketchpilot serve` printed (it ends with ?token=...).\n",
            )
        if request.headers.get("Upgrade", "").lower() == "websocket" and not (
            self.origin_allowed(request)
        ):
            return web.Response(status=403, text="403: WebSocket from another site refused.\n")
        response = await handler(request)
        if from_url and not response.prepared:
            response.set_cookie(COOKIE_NAME, self.token, httponly=True, samesite="Strict", path="/")
        return response


def _address(name: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(name)
    except ValueError:
        return None
