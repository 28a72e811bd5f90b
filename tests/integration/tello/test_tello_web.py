"""`sketchpilot serve --drone tello`, end to end: the web server flies the Tello driver,
which flies the Tello emulator in front of the real simulator, all on loopback."""

from __future__ import annotations

import asyncio
import io
import json
import math
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import aiohttp
import pytest
from tello_rig import pose_of, running_emulator

from sketchpilot.clock import WallClock
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.tello import TelloDrone
from sketchpilot.drone.tello.transport import TelloAddress
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

pytestmark = pytest.mark.slow

TOKEN = "tello-web-token-0123456789"


async def next_state(ws: aiohttp.ClientWebSocketResponse, want: set[str]) -> dict[str, Any]:
    while True:
        msg = await asyncio.wait_for(ws.receive(), 20)
        assert msg.type == aiohttp.WSMsgType.TEXT, msg
        obj: dict[str, Any] = json.loads(msg.data)
        if obj["type"] == "state" and obj["drone_state"] in want:
            return obj


def test_the_page_flies_a_tello_take_off_forward_and_land(tmp_path: Path) -> None:
    async def scenario() -> None:
        clock = WallClock()
        async with running_emulator(clock) as (emulator, sim):
            drone = TelloDrone(TelloAddress("127.0.0.1", emulator.port, 0, 0), clock=clock)
            options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, tmp_path)
            ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
            server = asyncio.create_task(
                serve(
                    DroneHandle(drone), options, clock, out=io.StringIO(), on_ready=ready.set_result
                )
            )
            try:
                link = urlsplit(await asyncio.wait_for(ready, 20))
                base = f"http://{link.netloc}"
                headers = {"Authorization": f"Bearer {TOKEN}"}
                async with aiohttp.ClientSession(headers=headers) as http:
                    await fly_from_the_page(http, base, sim)
            finally:
                server.cancel()
                await asyncio.gather(server, return_exceptions=True)

    asyncio.run(asyncio.wait_for(scenario(), 100))


async def fly_from_the_page(http: aiohttp.ClientSession, base: str, sim: Any) -> None:
    state = await (await http.get(f"{base}/api/state")).json()
    while state["drone_state"] == "connecting":  # until the first Tello state arrives
        await asyncio.sleep(0.05)
        state = await (await http.get(f"{base}/api/state")).json()
    assert state["drone_state"] == "landed"
    assert state["battery_pct"] > 50
    async with http.get(f"{base}/video.mjpg") as video:
        first = await asyncio.wait_for(video.content.readuntil(b"\xff\xd9"), 20)
        assert b"\xff\xd8" in first  # a JPEG of the decoded Tello video
    async with http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws:
        await ws.send_json({"type": "button", "action": "takeoff"})
        await next_state(ws, {"hovering", "flying"})
        while pose_of(sim).z_m < 0.5:
            await asyncio.sleep(0.05)
        start = pose_of(sim)
        stroke = {"type": "stroke", "pad": "translate", "points": [[0.5, 0.5], [0.5, 0.1]]}
        await ws.send_json({**stroke, "phase": "start"})
        for _ in range(15):  # hold the stroke for 1.5 s, refreshed as the page does
            await asyncio.sleep(0.1)
            await ws.send_json({**stroke, "phase": "move"})
        await ws.send_json({"type": "stroke", "pad": "translate", "phase": "end", "points": []})
        end = pose_of(sim)
        along = (end.x_m - start.x_m) * math.cos(start.yaw_rad) + (end.y_m - start.y_m) * math.sin(
            start.yaw_rad
        )
        assert along > 0.2
        await ws.send_json({"type": "button", "action": "land"})
        await next_state(ws, {"landed"})
        assert pose_of(sim).z_m < 0.3
