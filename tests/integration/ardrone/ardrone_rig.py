"""`serve --drone ardrone` on a free port, pointed at an AR.Drone port base, with a
WebSocket and an HTTP session on it (for the web tests of this folder)."""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import math
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import aiohttp

from sketchpilot.cli import build_parser
from sketchpilot.clock import Clock
from sketchpilot.drone.factory import build_drone
from sketchpilot.drone.sim import SimDrone
from sketchpilot.geometry import Pose
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

TOKEN = "ardrone-web-token-0123456789"


@dataclass
class Page:
    base: str
    http: aiohttp.ClientSession
    ws: aiohttp.ClientWebSocketResponse

    async def state(self) -> dict[str, Any]:
        result: dict[str, Any] = await (await self.http.get(f"{self.base}/api/state")).json()
        return result


@contextlib.asynccontextmanager
async def served(port_base: int, clock: Clock, data_dir: Path) -> AsyncIterator[Page]:
    args = build_parser().parse_args(
        [
            "serve",
            "--drone",
            "ardrone",
            "--ardrone-host",
            "127.0.0.1",
            "--ardrone-port-base",
            str(port_base),
        ]
    )
    handle = build_drone(args, clock)
    options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, data_dir)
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


async def sketch_forward(ws: aiohttp.ClientWebSocketResponse, hold_s: float) -> None:
    """A forward stroke on the translation pad, refreshed as the page does."""
    stroke = {"type": "stroke", "pad": "translate", "points": [[0.5, 0.5], [0.5, 0.1]]}
    await ws.send_json({**stroke, "phase": "start"})
    for _ in range(round(hold_s / 0.1)):
        await asyncio.sleep(0.1)
        await ws.send_json({**stroke, "phase": "move"})


async def end_stroke(ws: aiohttp.ClientWebSocketResponse) -> None:
    await ws.send_json({"type": "stroke", "pad": "translate", "phase": "end", "points": []})
