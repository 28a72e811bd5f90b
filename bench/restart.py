"""`serve` killed (SIGKILL) in flight with the Tello emulator, and started again.

The emulator (on the simulator, in this process) keeps the drone in the air: a Tello
hovers on its last ``rc`` and lands by itself only after 15 s without a command. A
`sketchpilot serve --drone tello` child process takes off from the page and is killed
mid-flight; a second one is started on the same ports. Printed: the time from the kill
to the new page's first state, what that page shows then and once the heights have
come in (flying or landed, against the simulator's truth), and whether the new `serve`
landed it. Run it on a quiet machine for figures; a loaded one shows the same order.

    python bench/restart.py [--runs N]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import aiohttp

from sketchpilot.clock import WallClock
from sketchpilot.drone.sim import SimDrone
from sketchpilot.sim.emulate.tello import TelloEmulator, TelloEmulatorConfig, tello_sim_config

TOKEN = "restart-bench-token-0123456789"


def free_port_base() -> int:
    """A command port N with N+1 and N+2222 free too (the driver's state and video)."""
    while True:
        socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(3)]
        try:
            socks[0].bind(("127.0.0.1", 0))
            base = int(socks[0].getsockname()[1])
            if base + 2222 > 65535:
                continue
            socks[1].bind(("127.0.0.1", base + 1))
            socks[2].bind(("127.0.0.1", base + 2222))
            return base
        except OSError:
            continue
        finally:
            for sock in socks:
                sock.close()


async def start_serve(base: int, data_dir: Path) -> tuple[asyncio.subprocess.Process, str]:
    process = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "sketchpilot", "serve", "--drone", "tello",
        "--tello-host", "127.0.0.1", "--tello-port-base", str(base), "--port", "0",
        "--token", TOKEN, "--data", str(data_dir),
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    assert process.stdout is not None
    while True:
        line = (await asyncio.wait_for(process.stdout.readline(), 90)).decode()
        if not line:
            raise SystemExit("serve exited before it printed its link")
        if "token=" in line:
            return process, line.strip().split("/?")[0]


async def next_state(
    ws: aiohttp.ClientWebSocketResponse, want: Callable[[dict[str, Any]], bool], timeout_s: float
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while True:
        msg = await asyncio.wait_for(ws.receive(), max(0.01, deadline - time.monotonic()))
        obj: dict[str, Any] = json.loads(msg.data)
        if obj["type"] == "state" and want(obj):
            return obj


def up(state: dict[str, Any]) -> bool:
    return state["drone_state"] in ("hovering", "flying")


async def one_run(data_dir: Path) -> dict[str, Any]:
    clock = WallClock()
    base = free_port_base()
    sim = SimDrone(tello_sim_config(), clock=clock, paced=True)
    config = TelloEmulatorConfig.from_port_base(base)
    emulator = TelloEmulator(sim, clock=clock, config=config, truth=lambda: sim.last_truth)
    await emulator.start()
    row: dict[str, Any] = {}
    headers = {"Authorization": f"Bearer {TOKEN}"}
    try:
        first, url = await start_serve(base, data_dir)
        try:
            async with (
                aiohttp.ClientSession(headers=headers) as http,
                http.ws_connect(f"{url}/ws", headers={"Origin": url}) as ws,
            ):
                await next_state(ws, lambda s: s["drone_state"] == "landed", 60)
                await ws.send_json({"type": "button", "action": "takeoff"})
                await next_state(ws, up, 60)
                await asyncio.sleep(2.0)
        finally:
            first.kill()  # SIGKILL: no landing, no closing of anything
            await first.wait()
        killed = time.monotonic()
        second, url = await start_serve(base, data_dir)
        try:
            async with (
                aiohttp.ClientSession(headers=headers) as http,
                http.ws_connect(f"{url}/ws", headers={"Origin": url}) as ws,
            ):
                state = await next_state(ws, lambda s: True, 30)
                row["first_state_s"] = time.monotonic() - killed
                row["first_shown"] = state["drone_state"]
                truth = sim.last_telemetry
                row["truth"] = truth.state.value if truth is not None else "?"
                shown = await next_state(ws, lambda s: s["drone_state"] != "connecting", 30)
                if not up(shown) and truth is not None and truth.state.airborne:
                    shown = await next_state(ws, up, 5)
                row["shown_s"] = time.monotonic() - killed
                row["shown"] = shown["drone_state"]
                if up(shown):
                    await ws.send_json({"type": "button", "action": "land"})
                    await next_state(ws, lambda s: s["drone_state"] == "landed", 30)
                    row["landed_by_new_serve"] = True
                else:
                    row["landed_by_new_serve"] = False
        finally:
            second.terminate()
            await second.wait()
        row["auto_landings"] = emulator.auto_landings
    finally:
        await emulator.close()
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1, help="kills to measure (default 1)")
    args = parser.parse_args()
    print(
        "| run | kill to first state | first shown | drone then | shown | after "
        "| landed by new serve |"
    )
    print("|---|---|---|---|---|---|---|")
    for run in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="restart-") as data_dir:
            row = asyncio.run(one_run(Path(data_dir)))
        print(
            f"| {run + 1} | {row['first_state_s']:.1f} s | {row['first_shown']} | "
            f"{row['truth']} | {row['shown']} | {row['shown_s']:.1f} s | "
            f"{'yes' if row['landed_by_new_serve'] else 'no'} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
