"""`serve` flies the AR.Drone emulator through a bad Wi-Fi link (the netfault relays):
20% loss each way and 40 +- 20 ms of delay, then a 3 s blackout that the driver and
the page live through without a restart."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any

import pytest
from ardrone_rig import (
    Page,
    end_stroke,
    forward_m,
    next_message,
    pose_of,
    served,
    sketch_forward,
)

from page_rig import live_through_a_blackout, take_off
from sketchpilot.drone.sim import SimDrone
from sketchpilot.netfault import FaultyLink, LinkFaults, open_ardrone_link

pytestmark = pytest.mark.slow


def test_serve_flies_through_a_lossy_link_and_comes_back_by_itself_after_a_blackout(
    tmp_path: Path, emulated_ardrone: Callable[..., AbstractAsyncContextManager[Any]]
) -> None:
    async def scenario() -> None:
        async with emulated_ardrone() as (sim, emulator, clock):
            wifi = LinkFaults.wifi(loss=0.2, delay_s=0.04, jitter_s=0.02)
            link, ports = await open_ardrone_link(emulator.ports, wifi, clock=clock, seed=11)
            try:
                async with served(ports.port_base, clock, tmp_path) as page:
                    await fly_it(sim, link, page)
            finally:
                await link.close()

    asyncio.run(asyncio.wait_for(scenario(), 170))


async def fly_it(sim: SimDrone, link: FaultyLink, page: Page) -> None:
    ws = page.ws
    start = await take_off(ws, sim)
    # Forward flight through the lossy link, sketched as the page does.
    await sketch_forward(ws, 1.5)
    assert forward_m(start, pose_of(sim)) > 0.2
    state = await page.state()
    assert state["video_fps"] > 0.5, state  # video comes through too (fps: bench/links.py)
    assert link.counts("up").dropped > 0 and link.counts("down").dropped > 0

    # The radio goes silent for 3 s while the pilot still holds the stroke forward;
    # the drone's own watchdog holds it in the air, hovering.
    await live_through_a_blackout(sim, link, page, in_the_dark=end_stroke)

    # It obeys again: it lands.
    await ws.send_json({"type": "button", "action": "land"})
    await next_message(ws, lambda m: m["type"] == "state" and m["drone_state"] == "landed", 20)
