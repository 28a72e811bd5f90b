"""Hostile or careless traffic against the real server on loopback: numbers too big for
a float, HEAD requests, foreign Host names, downloads cut short, and a crowd of clients
(the state message must not grow with it)."""

from __future__ import annotations

import asyncio
import json
import logging
from pathlib import Path

import numpy as np
import pytest
from aiohttp import ClientSession, web
from stop_rig import AUTH, TOKEN, StopRig, answered, receive, run

from sketchpilot.dataset.store import CollectionWriter
from sketchpilot.geometry import BoxPx
from sketchpilot.web.auth import Auth
from sketchpilot.web.gallery import Gallery

HUGE = "1" + "0" * 309  # past the largest float


def _problems(caplog: pytest.LogCaptureFixture, level: int) -> list[logging.LogRecord]:
    return [r for r in caplog.records if r.levelno >= level]


def test_integers_too_big_for_a_float_get_the_nan_error_and_one_log_line(
    caplog: pytest.LogCaptureFixture,
) -> None:
    texts = [
        f'{{"type": "ping", "t_ms": {HUGE}}}',
        f'{{"type": "ping", "t_ms": -{HUGE}}}',
        f'{{"type": "stroke", "pad": "yaw", "phase": "start", "points": [[0.5, {HUGE}]]}}',
        f'{{"type": "target", "box_px": [1, 2, {HUGE}, 4]}}',
        f'{{"type": "settings", "speed_limit": {HUGE}}}',
        f'{{"type": "orbit", "action": "start", "speed_deg_s": {HUGE}}}',
        f'{{"type": "stick", "roll": 0, "pitch": {HUGE}, "vz": 0, "yaw_rate": 0}}',
    ]

    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_str('{"type": "ping", "t_ms": NaN}')
        nan = await receive(ws, "event")
        for text in texts:
            await ws.send_str(text)
            event = await receive(ws, "event")
            assert (event["level"], event["code"]) == (nan["level"], nan["code"]), text
            assert len(event["text"]) < 200  # the number is not echoed back
        await answered(ws)
        await ws.close()
        # A client that reconnects to do it again and again.
        for _ in range(30):
            ws = await r.ws()
            await ws.send_str(texts[0])
            assert (await receive(ws, "event"))["code"] == "invalid_message"
            await ws.close()
        ws = await r.ws()
        await answered(ws)

    with caplog.at_level(logging.INFO):
        run(scenario)
    assert not _problems(caplog, logging.ERROR)
    warnings = _problems(caplog, logging.WARNING)
    assert len(warnings) == 1 and len(warnings[0].getMessage()) < 400


async def _raw(r: StopRig, request: str) -> bytes:
    """Send one raw HTTP/1.1 request; everything the server sends within 2 s."""
    server = r.client.server
    reader, writer = await asyncio.open_connection(server.host, server.port)
    writer.write(request.encode())
    await writer.drain()
    data = b""
    try:
        while chunk := await asyncio.wait_for(reader.read(65536), 2.0):
            data += chunk
    except TimeoutError:
        pass  # a stream that goes on
    writer.close()
    return data


def _collect(root: Path, name: str, count: int, size: tuple[int, int] = (90, 160)) -> None:
    rng = np.random.default_rng(7)
    with CollectionWriter(root, name, jpeg_quality=95) as writer:
        for k in range(count):
            image = rng.integers(0, 256, (*size, 3), dtype=np.uint8)  # does not compress
            box = BoxPx(10, 10, 40, 30)
            writer.add(image, box_px=box, psr=25.0, capture_time_s=k, frame_id=k, label="ball")


def test_head_answers_every_route_with_headers_only(tmp_path: Path) -> None:
    _collect(tmp_path, "ball-1", 2)
    image = next((tmp_path / "ball-1" / "images").iterdir()).name
    paths = [
        "/",
        "/api/state",
        "/video.mjpg",
        "/static/js/main.js",
        "/api/collections",
        "/api/collections/ball-1",
        "/api/collections/ball-1/zip",
        f"/data/ball-1/images/{image}",
    ]

    async def scenario(r: StopRig) -> None:
        host = f"127.0.0.1:{r.client.server.port}"
        for path in paths:
            got = await _raw(
                r,
                f"HEAD {path} HTTP/1.1\r\nHost: {host}\r\nAuthorization: Bearer {TOKEN}\r\n"
                "Connection: close\r\n\r\n",
            )
            head, _, body = got.partition(b"\r\n\r\n")
            assert head.startswith(b"HTTP/1.1 200"), (path, head)
            assert body == b"", (path, body[:80])

    run(scenario, data_dir=tmp_path)


def test_host_names_not_ours_are_refused_even_with_the_token_and_their_own_origin() -> None:
    async def scenario(r: StopRig) -> None:
        port = r.client.server.port
        for host, status in (
            ("evil.com:8111", 403),
            ("127.0.0.1.evil.com", 403),
            (f"127.0.0.1:{port}", 200),
            (f"localhost:{port}", 200),
            ("drone.example:8111", 200),  # named by --allow-origin
        ):
            response = await r.client.get("/api/state", headers={**AUTH, "Host": host})
            assert response.status == status, host
        upgrade = {
            **AUTH,
            "Host": "evil.com:8111",
            "Origin": "http://evil.com:8111",
            "Connection": "Upgrade",
            "Upgrade": "websocket",
            "Sec-WebSocket-Version": "13",
            "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
        }
        response = await r.client.get("/ws", headers=upgrade)
        assert response.status == 403
        assert "host name" in await response.text()
        assert not r.hub.sessions

    run(scenario, auth=Auth(TOKEN, frozenset({"http://drone.example:8111"})))


def test_a_download_cut_short_is_not_logged_as_an_error(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    _collect(tmp_path, "big", 24, size=(480, 640))  # about 8 MB of zip

    async def main() -> None:
        # Served as `sketchpilot serve` does (aiohttp's test server would cancel the
        # handler when the client goes away, which hides what happens in production).
        app = web.Application(middlewares=[Auth(TOKEN).middleware])
        Gallery(tmp_path).add_routes(app)
        runner = web.AppRunner(app, access_log=None)
        await runner.setup()
        site = web.TCPSite(runner, "127.0.0.1", 0)
        await site.start()
        port = runner.addresses[0][1]
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.write(
                f"GET /api/collections/big/zip HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                f"Authorization: Bearer {TOKEN}\r\n\r\n".encode()
            )
            await writer.drain()
            got = b""
            while len(got) < 300_000:  # part of the zip, then the user cancels
                got += await asyncio.wait_for(reader.read(65536), 10)
            assert got.startswith(b"HTTP/1.1 200")
            writer.transport.abort()
            for _ in range(250):  # until the server has noticed
                await asyncio.sleep(0.02)
                if any("cancelled" in rec.getMessage() for rec in caplog.records):
                    break
            async with ClientSession() as session:  # the server goes on
                response = await session.get(
                    f"http://127.0.0.1:{port}/api/collections", headers=AUTH
                )
                assert response.status == 200
        finally:
            await runner.cleanup()

    with caplog.at_level(logging.INFO):
        asyncio.run(main())
    assert not _problems(caplog, logging.ERROR)
    assert any("cancelled" in rec.getMessage() for rec in caplog.records)


def test_the_state_message_does_not_grow_with_the_number_of_clients() -> None:
    async def scenario(r: StopRig) -> None:
        first = await r.ws()
        alone = await receive(first, "state")
        crowd = [await r.ws() for _ in range(40)]
        later = await receive(first, "state", lambda m: m["client_count"] == 41)
        assert "clients" not in later and later["pilot"] is None
        # Only the clock's digits may differ.
        assert abs(len(json.dumps(later)) - len(json.dumps(alone))) <= 8
        for ws in crowd:
            await ws.close()

    run(scenario)


def test_the_one_who_presses_stop_is_shown_the_zero_command_first() -> None:
    async def scenario(r: StopRig) -> None:
        a, b = await r.ws(), await r.ws()
        await a.send_json({"type": "button", "action": "takeoff"})
        await a.send_json(
            {"type": "stroke", "pad": "yaw", "phase": "start", "points": [[0.5, 0.5], [0.1, 0.5]]}
        )
        await answered(a)
        await r.fly(0.05)
        assert r.drone.command.yaw_rate > 0
        await b.send_json({"type": "button", "action": "stop"})
        shown = await receive(b, "state", lambda m: m["stopped"])
        assert shown["command"] == [0.0, 0.0, 0.0, 0.0]

    run(scenario)
