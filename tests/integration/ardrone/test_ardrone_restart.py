"""`serve` killed (SIGKILL) in flight, and started again: the AR.Drone emulator holds
the drone in the air on its own watchdog, the new `serve` finds it as it is, shows it,
and lands it; the flight log the killed one was writing is still there and readable."""

from __future__ import annotations

import asyncio
import json
import os
import sys
import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any

import aiohttp
import pytest
from ardrone_rig import flying, next_message, pose_of, sketch_forward

from sketchpilot.drone.api import DroneState
from sketchpilot.log.reader import read_flight_log

pytestmark = pytest.mark.slow

TOKEN = "restart-token-0123456789"


async def start_serve(port_base: int, data_dir: Path) -> tuple[asyncio.subprocess.Process, str]:
    process = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "sketchpilot",
        "serve",
        "--drone",
        "ardrone",
        "--ardrone-host",
        "127.0.0.1",
        "--ardrone-port-base",
        str(port_base),
        "--port",
        "0",
        "--token",
        TOKEN,
        "--data",
        str(data_dir),
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.DEVNULL,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert process.stdout is not None
    while True:
        line = (await asyncio.wait_for(process.stdout.readline(), 90)).decode()
        assert line, "serve exited before it printed its link"
        if "token=" in line:
            return process, line.strip().split("/?")[0]


def test_a_new_serve_finds_the_drone_a_killed_one_left_flying_and_lands_it(
    tmp_path: Path, emulated_ardrone: Callable[..., AbstractAsyncContextManager[Any]]
) -> None:
    async def scenario() -> None:
        # The watchdog hovers 2 s, then (longer than the drone's 2 s, so that the new
        # serve can be started in time on a busy machine) 8 s before it lands.
        async with emulated_ardrone(land_after_s=8.0) as (sim, emulator, _clock):
            base_port = emulator.ports.port_base
            first, base = await start_serve(base_port, tmp_path)
            try:
                async with (
                    aiohttp.ClientSession(headers={"Authorization": f"Bearer {TOKEN}"}) as http,
                    http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws,
                ):
                    await ws.send_json({"type": "button", "action": "takeoff"})
                    await next_message(ws, flying, 30)
                    while pose_of(sim).z_m < 0.5:
                        await asyncio.sleep(0.05)
                    await sketch_forward(ws, 1.0)
                    first.kill()  # SIGKILL: no landing, no closing of anything
                    await first.wait()
            finally:
                if first.returncode is None:
                    first.kill()
            killed = time.monotonic()
            logs = sorted((tmp_path / "logs").glob("*.mcap"))
            assert len(logs) == 1
            second, base = await start_serve(base_port, tmp_path)
            try:
                async with (
                    aiohttp.ClientSession(headers={"Authorization": f"Bearer {TOKEN}"}) as http,
                    http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws,
                ):
                    state = await next_message(ws, lambda m: m["type"] == "state", 10)
                    truth = sim.last_telemetry
                    assert truth is not None
                    if time.monotonic() - killed < 9.0:
                        # Found in the air, hovering on the watchdog: shown so, kept so.
                        assert truth.state.airborne, truth
                        state = await next_message(ws, flying, 10)
                        assert pose_of(sim).z_m > 0.5
                        await ws.send_json({"type": "button", "action": "land"})
                    else:  # the machine was slow: the watchdog had landed it
                        assert truth.state is DroneState.LANDED
                    state = await next_message(
                        ws, lambda m: m["type"] == "state" and m["drone_state"] == "landed", 30
                    )
                    assert pose_of(sim).z_m < 0.2
                    assert not state["warnings"] or not any(
                        "lost" in w.lower() for w in state["warnings"]
                    ), state
            finally:
                second.terminate()
                await asyncio.wait_for(second.wait(), 30)
        # The killed serve's log: cut short, still read, with its flight in it.
        record = read_flight_log(logs[0])
        assert not record.complete
        assert len(record.telemetry) > 10 and len(record.commands) > 10
        assert any(t.value.state.airborne for t in record.telemetry)
        assert logs[0] in sorted((tmp_path / "logs").glob("*.mcap"))  # not overwritten
        json.dumps(record.metadata)

    asyncio.run(asyncio.wait_for(scenario(), 170))
