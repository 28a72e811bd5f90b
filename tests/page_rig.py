"""`serve` on a free port flying a given drone, with a WebSocket and an HTTP session on
it, and what a page does and sees (for the web tests of the drone protocols)."""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import aiohttp

from sketchpilot.clock import Clock
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.geometry import Pose
from sketchpilot.netfault import FaultyLink, LinkFaults
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

TOKEN = "drone-web-token-0123456789"


@dataclass
class Page:
    base: str
    http: aiohttp.ClientSession
    ws: aiohttp.ClientWebSocketResponse

    async def state(self) -> dict[str, Any]:
        result: dict[str, Any] = await (await self.http.get(f"{self.base}/api/state")).json()
        return result


@contextlib.asynccontextmanager
async def serve_page(
    handle: DroneHandle, clock: Clock, data_dir: Path, *, tracker: str = "default"
) -> AsyncIterator[Page]:
    """`serve` flying `handle`'s drone, and a page on it."""
    options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, data_dir, tracker=tracker)
    ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
    server = asyncio.create_task(
        serve(handle, options, clock, out=io.StringIO(), on_ready=ready.set_result)
    )
    try:
        await asyncio.wait({ready, server}, timeout=90, return_when=asyncio.FIRST_COMPLETED)
        if server.done():
            server.result()  # serve failed: its error, not a timeout
        base = f"http://{urlsplit(await asyncio.wait_for(ready, 1)).netloc}"
        headers = {"Authorization": f"Bearer {TOKEN}"}
        async with (
            aiohttp.ClientSession(headers=headers) as http,
            http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws,
        ):
            yield Page(base, http, ws)
    finally:
        server.cancel()
        await asyncio.gather(server, return_exceptions=True)


async def next_message(
    ws: aiohttp.ClientWebSocketResponse, want: Callable[[dict[str, Any]], bool], timeout_s: float
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while True:
        msg = await asyncio.wait_for(ws.receive(), max(0.01, deadline - time.monotonic()))
        assert msg.type == aiohttp.WSMsgType.TEXT, msg
        obj: dict[str, Any] = json.loads(msg.data)
        if want(obj):
            return obj


def flying(message: dict[str, Any]) -> bool:
    return message["type"] == "state" and message["drone_state"] in {"hovering", "flying"}


def pose_of(sim: SimDrone) -> Pose:
    truth = sim.last_truth
    assert truth is not None
    return truth.pose


def forward_m(start: Pose, end: Pose) -> float:
    """How far `end` is ahead of `start`, along start's heading."""
    dx, dy = end.x_m - start.x_m, end.y_m - start.y_m
    return dx * math.cos(start.yaw_rad) + dy * math.sin(start.yaw_rad)


async def take_off(ws: aiohttp.ClientWebSocketResponse, sim: SimDrone) -> Pose:
    """Press Take off; once the page shows the drone flying and the simulator has it
    above 0.5 m, its pose."""
    await ws.send_json({"type": "button", "action": "takeoff"})
    await next_message(ws, flying, 30)
    while pose_of(sim).z_m < 0.5:
        await asyncio.sleep(0.05)
    return pose_of(sim)


async def sketch_forward(
    ws: aiohttp.ClientWebSocketResponse,
    hold_s: float,
    *,
    until: Callable[[], bool] | None = None,
    max_s: float = 0.0,
) -> None:
    """A forward stroke on the translation pad, refreshed as the page does, for
    `hold_s`, then on while `until` is false, up to `max_s` in all."""
    stroke = {"type": "stroke", "pad": "translate", "points": [[0.5, 0.5], [0.5, 0.1]]}
    await ws.send_json({**stroke, "phase": "start"})
    for refresh in range(round(max(hold_s, max_s) / 0.1)):
        if refresh >= round(hold_s / 0.1) and (until is None or until()):
            return
        await asyncio.sleep(0.1)
        await ws.send_json({**stroke, "phase": "move"})


async def end_stroke(ws: aiohttp.ClientWebSocketResponse) -> None:
    await ws.send_json({"type": "stroke", "pad": "translate", "phase": "end", "points": []})


async def live_through_a_blackout(
    sim: SimDrone,
    link: FaultyLink,
    page: Page,
    in_the_dark: Callable[[aiohttp.ClientWebSocketResponse], Awaitable[None]],
) -> None:
    """A 3 s blackout of `link` with the drone in the air: the page hears of the loss
    within the driver's 2 s link timeout and shows it, the pilot does `in_the_dark`
    (nothing of which may be flown later), the drone hovers on its own, and when the
    link returns the driver reconnects by itself, the page hears of it, the drone
    is flying, and the video comes again."""
    ws = page.ws
    link.set_faults(LinkFaults())
    link.black_out(3.0)
    dark = time.monotonic()
    lost = await next_message(ws, lambda m: m.get("code") == "link_lost", 10)
    assert "lost" in lost["text"].lower()
    assert time.monotonic() - dark < 3.0
    await in_the_dark(ws)
    state = await page.state()
    assert any("lost" in w.lower() for w in state["warnings"]), state
    while time.monotonic() - dark < 2.9:
        await asyncio.sleep(0.1)
    assert pose_of(sim).z_m > 0.5
    held = pose_of(sim)
    await next_message(ws, lambda m: m.get("code") == "link_restored", 10)
    back = pose_of(sim)
    await next_message(ws, flying, 5)
    await asyncio.sleep(1.0)
    assert abs(forward_m(held, pose_of(sim))) < 0.3
    assert abs(forward_m(back, pose_of(sim))) < 0.15
    state = await page.state()
    assert not any("lost" in w.lower() for w in state["warnings"]), state
    assert state["video_fps"] > 0, state
