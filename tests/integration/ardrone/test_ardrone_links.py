"""`serve` flies the AR.Drone emulator through a bad Wi-Fi link (the netfault relays):
20% loss each way and 40 +- 20 ms of delay, then a 3 s blackout that the driver and
the page live through without a restart."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any

import pytest
from ardrone_rig import (
    Page,
    end_stroke,
    flying,
    forward_m,
    next_message,
    pose_of,
    served,
    sketch_forward,
)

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
    await ws.send_json({"type": "button", "action": "takeoff"})
    await next_message(ws, flying, 30)
    while pose_of(sim).z_m < 0.5:
        await asyncio.sleep(0.05)
    # Forward flight through the lossy link, sketched as the page does.
    start = pose_of(sim)
    await sketch_forward(ws, 1.5)
    assert forward_m(start, pose_of(sim)) > 0.2
    state = await page.state()
    assert state["video_fps"] > 0.5, state  # video comes through too (fps: bench/links.py)
    assert link.counts("up").dropped > 0 and link.counts("down").dropped > 0

    # The radio goes silent for 3 s while the pilot still holds the stroke forward.
    link.set_faults(LinkFaults())
    link.black_out(3.0)
    dark = time.monotonic()
    lost = await next_message(ws, lambda m: m.get("code") == "link_lost", 10)
    assert "lost" in lost["text"].lower()
    assert time.monotonic() - dark < 3.0  # the driver's 2 s link timeout
    await end_stroke(ws)
    state = await page.state()
    assert any("lost" in w.lower() for w in state["warnings"]), state
    # The drone's own watchdog holds it in the air, hovering.
    while time.monotonic() - dark < 2.9:
        await asyncio.sleep(0.1)
    assert pose_of(sim).z_m > 0.5
    held = pose_of(sim)

    # The link returns: the driver reconnects by itself, the page hears of it, the
    # drone is flying, and the forward command from before the blackout is not flown.
    await next_message(ws, lambda m: m.get("code") == "link_restored", 10)
    back = pose_of(sim)
    await next_message(ws, flying, 5)
    await asyncio.sleep(1.0)
    assert abs(forward_m(held, pose_of(sim))) < 0.3
    assert abs(forward_m(back, pose_of(sim))) < 0.15
    state = await page.state()
    assert not any("lost" in w.lower() for w in state["warnings"]), state
    assert state["video_fps"] > 0, state

    # It obeys again: it lands.
    await ws.send_json({"type": "button", "action": "land"})
    await next_message(ws, lambda m: m["type"] == "state" and m["drone_state"] == "landed", 20)
