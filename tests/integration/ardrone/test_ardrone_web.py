"""`sketchpilot serve --drone ardrone`, end to end: the options a user types build the
driver, the web server flies it against the emulator in front of the real simulator,
and when the emulator stops, every page is told the link is lost."""

from __future__ import annotations

import asyncio
import io
import json
import math
import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import aiohttp
import pytest

from sketchpilot.cli import build_parser
from sketchpilot.drone.factory import build_drone
from sketchpilot.drone.sim import SimDrone
from sketchpilot.sim.emulate.ardrone import ArdroneEmulator
from sketchpilot.sim.truth import Pose
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

pytestmark = pytest.mark.slow

TOKEN = "ardrone-web-token-0123456789"


def pose_of(sim: SimDrone) -> Pose:
    truth = sim.last_truth
    assert truth is not None
    return truth.pose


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


def test_serve_flies_the_ardrone_emulator_and_the_page_hears_of_the_lost_link(
    tmp_path: Path, emulated_ardrone: Callable[..., AbstractAsyncContextManager[Any]]
) -> None:
    async def scenario() -> None:
        async with emulated_ardrone() as (sim, emulator, clock):
            assert isinstance(emulator, ArdroneEmulator)
            args = build_parser().parse_args(
                [
                    "serve",
                    "--drone",
                    "ardrone",
                    "--ardrone-host",
                    "127.0.0.1",
                    "--ardrone-port-base",
                    str(emulator.ports.port_base),
                ]
            )
            handle = build_drone(args, clock)
            options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, tmp_path)
            ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
            server = asyncio.create_task(
                serve(handle, options, clock, out=io.StringIO(), on_ready=ready.set_result)
            )
            try:
                base = f"http://{urlsplit(await asyncio.wait_for(ready, 30)).netloc}"
                headers = {"Authorization": f"Bearer {TOKEN}"}
                async with (
                    aiohttp.ClientSession(headers=headers) as http,
                    http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws,
                ):
                    await ws.send_json({"type": "button", "action": "takeoff"})
                    await next_message(
                        ws,
                        lambda m: (
                            m["type"] == "state" and m["drone_state"] in {"hovering", "flying"}
                        ),
                        30,
                    )
                    while pose_of(sim).z_m < 0.5:
                        await asyncio.sleep(0.05)
                    start = pose_of(sim)
                    points = [[0.5, 0.5], [0.5, 0.1]]
                    stroke = {"type": "stroke", "pad": "translate", "points": points}
                    await ws.send_json({**stroke, "phase": "start"})
                    for _ in range(15):  # hold it 1.5 s, refreshed as the page does
                        await asyncio.sleep(0.1)
                        await ws.send_json({**stroke, "phase": "move"})
                    await ws.send_json(
                        {"type": "stroke", "pad": "translate", "phase": "end", "points": []}
                    )
                    end = pose_of(sim)
                    along = (end.x_m - start.x_m) * math.cos(start.yaw_rad) + (
                        end.y_m - start.y_m
                    ) * math.sin(start.yaw_rad)
                    assert along > 0.2

                    await emulator.close()
                    stopped = time.monotonic()
                    event = await next_message(
                        ws, lambda m: m["type"] == "event" and m.get("code") == "link_lost", 10
                    )
                    assert time.monotonic() - stopped < 2.5  # the driver gives up after 2 s
                    assert "lost" in json.dumps(event).lower()
                    state = await (await http.get(f"{base}/api/state")).json()
                    assert any("lost" in w.lower() for w in state["warnings"]), state
            finally:
                server.cancel()
                await asyncio.gather(server, return_exceptions=True)

    asyncio.run(asyncio.wait_for(scenario(), 120))
