"""`serve` flies the Tello driver, which flies the Tello emulator in front of the real
simulator, through a bad Wi-Fi link (the netfault relays on its three channels): 20%
loss each way and 40 +- 20 ms of delay for take-off, forward flight, video and landing,
then a 3 s blackout that the driver and the page live through without a restart."""

from __future__ import annotations

import asyncio
from pathlib import Path

import aiohttp
import pytest
from tello_rig import running_emulator

from page_rig import (
    Page,
    end_stroke,
    forward_m,
    live_through_a_blackout,
    next_message,
    pose_of,
    serve_page,
    sketch_forward,
    take_off,
)
from sketchpilot.clock import WallClock
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.drone.tello import TelloDrone
from sketchpilot.drone.tello.transport import TelloAddress
from sketchpilot.netfault import LinkFaults, TelloLink, open_tello_link

pytestmark = pytest.mark.slow

WIFI = LinkFaults.wifi(loss=0.2, delay_s=0.04, jitter_s=0.02)


def test_the_page_flies_a_tello_through_a_lossy_link_and_after_a_blackout(tmp_path: Path) -> None:
    async def scenario() -> None:
        clock = WallClock()
        link = await open_tello_link(WIFI, clock=clock, seed=3)
        try:
            async with running_emulator(
                clock, state_port=link.state_port, video_port=link.video_port
            ) as (emulator, sim):
                command_port = link.relay_commands(("127.0.0.1", emulator.port))
                # Free local ports: the driver tells the drone with `port`, which the
                # link rewrites so that state and video come through it.
                drone = TelloDrone(TelloAddress("127.0.0.1", command_port, 0, 0), clock=clock)
                async with serve_page(DroneHandle(drone), clock, tmp_path) as page:
                    await fly_it(sim, link, page)
        finally:
            await link.close()

    asyncio.run(asyncio.wait_for(scenario(), 150))


async def fly_it(sim: SimDrone, link: TelloLink, page: Page) -> None:
    state = await page.state()
    while state["drone_state"] == "connecting":  # until the first Tello state arrives
        await asyncio.sleep(0.05)
        state = await page.state()
    assert state["drone_state"] == "landed" and state["battery_pct"] > 50
    async with page.http.get(f"{page.base}/video.mjpg") as video:
        first = await asyncio.wait_for(video.content.readuntil(b"\xff\xd9"), 20)
        assert b"\xff\xd8" in first  # a JPEG of the decoded Tello video
    ws = page.ws
    start = await take_off(ws, sim)
    # Held as the page holds it, until the drone has gone 30 cm (1.5 s on a quiet
    # machine; a busy one may stall this process's loop, which also runs the emulator).
    gone = lambda: forward_m(start, pose_of(sim)) > 0.3  # noqa: E731
    await sketch_forward(ws, 1.5, until=gone, max_s=5.0)
    await end_stroke(ws)
    assert forward_m(start, pose_of(sim)) > 0.2
    state = await page.state()
    assert state["video_fps"] > 0.5, state  # video comes through too (fps: bench/links.py)
    assert link.counts("up").dropped > 0 and link.counts("down").dropped > 0
    await asyncio.sleep(0.5)  # hovering: a Tello holds its last rc (see below)

    # The radio goes silent for 3 s. A Tello hovers on its last rc (hover here) and
    # lands by itself only after 15 s without a command.
    await live_through_a_blackout(sim, link, page, in_the_dark=stroke_in_the_dark)

    # It obeys again, through the lossy link: it lands.
    link.set_faults(WIFI)
    await ws.send_json({"type": "button", "action": "land"})
    await next_message(ws, lambda m: m["type"] == "state" and m["drone_state"] == "landed", 30)
    assert pose_of(sim).z_m < 0.3


async def stroke_in_the_dark(ws: aiohttp.ClientWebSocketResponse) -> None:
    """The pilot sketches forward into the dark."""
    await sketch_forward(ws, 0.5)
    await end_stroke(ws)
