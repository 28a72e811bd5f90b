"""`sketchpilot serve --drone ardrone`, end to end: the options a user types build the
driver, the web server flies it against the emulator in front of the real simulator,
and when the emulator stops, every page is told the link is lost."""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any

import pytest
from ardrone_rig import end_stroke, forward_m, next_message, pose_of, served, sketch_forward

from page_rig import take_off
from sketchpilot.sim.emulate.ardrone import ArdroneEmulator

pytestmark = pytest.mark.slow


def test_serve_flies_the_ardrone_emulator_and_the_page_hears_of_the_lost_link(
    tmp_path: Path, emulated_ardrone: Callable[..., AbstractAsyncContextManager[Any]]
) -> None:
    async def scenario() -> None:
        async with emulated_ardrone() as (sim, emulator, clock):
            assert isinstance(emulator, ArdroneEmulator)
            async with served(emulator.ports.port_base, clock, tmp_path) as page:
                ws = page.ws
                start = await take_off(ws, sim)
                await sketch_forward(ws, 1.5)  # held 1.5 s, refreshed as the page does
                await end_stroke(ws)
                assert forward_m(start, pose_of(sim)) > 0.2

                await emulator.close()
                stopped = time.monotonic()
                event = await next_message(
                    ws, lambda m: m["type"] == "event" and m.get("code") == "link_lost", 10
                )
                assert time.monotonic() - stopped < 2.5  # the driver gives up after 2 s
                assert "lost" in json.dumps(event).lower()
                state = await page.state()
                assert any("lost" in w.lower() for w in state["warnings"]), state

    asyncio.run(asyncio.wait_for(scenario(), 170))
