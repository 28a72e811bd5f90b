"""The access token and the Origin check, on a tiny aiohttp app over loopback."""

from __future__ import annotations

import asyncio

import pytest
from aiohttp import web
from aiohttp.test_utils import TestClient, TestServer

from sketchpilot.web.auth import COOKIE_NAME, Auth, new_token


async def _hello(request: web.Request) -> web.StreamResponse:
    return web.Response(text="hello")


def _check(auth: Auth, path: str, headers: dict[str, str]) -> tuple[int, str]:
    async def main() -> tuple[int, str]:
        app = web.Application(middlewares=[auth.middleware])
        app.router.add_get("/{tail:.*}", _hello)
        async with TestClient(TestServer(app, host="127.0.0.1", port=0)) as client:
            response = await client.get(path, headers=headers)
            return response.status, (response.cookies.get(COOKIE_NAME, None) and "cookie") or ""

    return asyncio.run(main())


def test_new_tokens_are_long_and_different() -> None:
    tokens = {new_token() for _ in range(20)}
    assert len(tokens) == 20 and all(len(t) >= 32 for t in tokens)


def test_matching_is_exact() -> None:
    auth = Auth("abcdefgh-1234")
    assert auth.matches("abcdefgh-1234")
    assert not auth.matches("abcdefgh-123")
    assert not auth.matches("abcdefgh-12345")
    assert not auth.matches("")
    assert not auth.matches(None)


@pytest.mark.parametrize("token", ["short", "has space inside", "quote'token", "semi;colon1"])
def test_unsafe_or_short_tokens_are_refused(token: str) -> None:
    with pytest.raises(ValueError, match="token"):
        Auth(token)


def test_token_in_query_sets_a_strict_http_only_cookie() -> None:
    assert _check(Auth("abcdefgh-1234"), "/?token=abcdefgh-1234", {}) == (200, "cookie")


def test_bearer_header_and_cookie_are_accepted_and_nothing_else() -> None:
    auth = Auth("abcdefgh-1234")
    assert _check(auth, "/api", {"Authorization": "Bearer abcdefgh-1234"}) == (200, "")
    assert _check(auth, "/api", {"Cookie": f"{COOKIE_NAME}=abcdefgh-1234"}) == (200, "")
    assert _check(auth, "/api", {"Authorization": "Basic abcdefgh-1234"})[0] == 401
    assert _check(auth, "/api?token=wrong-token", {})[0] == 401
    assert _check(auth, "/healthz", {})[0] == 200


def test_websocket_upgrades_from_other_origins_are_refused() -> None:
    auth = Auth("abcdefgh-1234", frozenset({"https://pilot.example"}))
    upgrade = {"Authorization": "Bearer abcdefgh-1234", "Upgrade": "websocket"}
    assert _check(auth, "/ws", {**upgrade, "Origin": "http://evil.example"})[0] == 403
    assert _check(auth, "/ws", {**upgrade, "Origin": "null"})[0] == 403
    assert _check(auth, "/ws", {**upgrade, "Origin": "https://pilot.example"})[0] == 200
    assert _check(auth, "/ws", upgrade)[0] == 200


def test_host_names_are_checked_against_the_listening_address_and_the_extra_origins() -> None:
    loopback = Auth("abcdefgh-1234", frozenset({"https://pilot.example"}))
    for host in ("127.0.0.1:8080", "localhost:8080", "[::1]:8080", "127.0.0.2", None):
        assert loopback.host_allowed(host), host
    for host in ("evil.com:8111", "192.168.1.5:8080", "127.0.0.1.evil.com", "", ":80", "[::1"):
        assert not loopback.host_allowed(host), host
    assert loopback.host_allowed("pilot.example") and loopback.host_allowed("PILOT.example:443")
    every = Auth("abcdefgh-1234", listen_host="0.0.0.0", machine_names=frozenset({"dronebox"}))
    for host in ("192.168.1.5:8080", "[fe80::1]:8080", "dronebox:8080", "localhost"):
        assert every.host_allowed(host), host
    # A name can be re-pointed at this computer by whoever runs its DNS: not an address.
    assert not every.host_allowed("evil.com:8080")
    one = Auth("abcdefgh-1234", listen_host="192.168.1.5")
    assert one.host_allowed("192.168.1.5:8080")
    assert not one.host_allowed("localhost:8080") and not one.host_allowed("10.0.0.1:8080")
