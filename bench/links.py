"""The drone links under bad Wi-Fi: `serve` flying the AR.Drone emulator and the Tello
emulator through the netfault relays, one fault profile after another.

For each profile (clean; 5%, 20% and 40% loss each way; 100 ms delay each way; a 3 s
blackout) the drone hovers for `--seconds` under it, then, printed per profile:

- commands/s: command datagrams that reached the drone per second (AR.Drone: AT
  REF + PCMD every 30 ms, about 33 on a clean link; Tello: ``rc`` as the control loop
  sends it, capped at 100 a second, plus the keep-alive), and which share of those
  sent that is;
- video fps: frames the server decoded per second (the page's `video_fps`);
- lost after: for the blackout, time from its start to the page's `link_lost` event
  (the driver's link timeout is 2 s);
- flying again: from the link's return to the page's `link_restored` event with the
  drone reported flying again (the driver reconnects by itself).

For each protocol one simulator, one emulator and one `serve` for the whole run; the
relays' faults are changed between profiles.

    python bench/links.py [--seconds S] [--seed N] [--drone ardrone|tello|both]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import io
import json
import sys
import tempfile
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import aiohttp

from sketchpilot.cli import build_parser
from sketchpilot.clock import WallClock
from sketchpilot.drone.factory import DroneHandle, build_drone
from sketchpilot.drone.sim import SimDrone
from sketchpilot.drone.tello import TelloDrone
from sketchpilot.drone.tello.transport import TelloAddress
from sketchpilot.netfault import (
    FaultProfile,
    FaultyLink,
    LinkFaults,
    open_ardrone_link,
    open_tello_link,
)
from sketchpilot.sim.emulate.ardrone import ArdroneEmulator, EmulatorConfig
from sketchpilot.sim.emulate.tello import TelloEmulator, TelloEmulatorConfig, tello_sim_config
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

TOKEN = "links-bench-token-0123456789"
PROFILES: list[tuple[str, LinkFaults | None]] = [
    ("clean", LinkFaults()),
    ("5% loss", LinkFaults.wifi(0.05)),
    ("20% loss", LinkFaults.wifi(0.20)),
    ("40% loss", LinkFaults.wifi(0.40)),
    ("100 ms delay", LinkFaults.symmetric(FaultProfile(delay_s=0.1))),
    ("3 s blackout", None),
]


class Page:
    """One WebSocket client: the newest state, and when each event code first came."""

    def __init__(self, ws: aiohttp.ClientWebSocketResponse) -> None:
        self.ws = ws
        self.state: dict[str, Any] = {}
        self.events: dict[str, float] = {}

    async def listen(self) -> None:
        async for msg in self.ws:
            if msg.type != aiohttp.WSMsgType.TEXT:
                continue
            obj = json.loads(msg.data)
            if obj["type"] == "state":
                self.state = obj
            elif obj["type"] == "event":
                self.events.setdefault(obj["code"], time.monotonic())

    def flying(self) -> bool:
        return self.state.get("drone_state") in ("hovering", "flying")

    async def wait(self, condition: Any, timeout_s: float) -> float | None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                return None
            await asyncio.sleep(0.01)
        return time.monotonic()


async def _profile(
    name: str, faults: LinkFaults | None, link: FaultyLink, page: Page, seconds: float
) -> dict[str, Any]:
    row: dict[str, Any] = {"profile": name}
    link.set_faults(faults if faults is not None else LinkFaults())
    up0 = link.counts("up")
    fps: list[float] = []
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        await asyncio.sleep(0.5)
        fps.append(float(page.state.get("video_fps") or 0.0))
    # Delivered datagrams on the AT and navdata-wake relays; wakes are rare once
    # navdata flows, so this is the AT commands' rate.
    up = link.counts("up")
    row["commands_per_s"] = (up.delivered - up0.delivered) / (time.monotonic() - start)
    row["delivered_pct"] = 100 * (up.delivered - up0.delivered) / max(1, up.received - up0.received)
    row["video_fps"] = sum(fps[len(fps) // 2 :]) / max(1, len(fps) - len(fps) // 2)
    if faults is None:
        page.events.pop("link_lost", None)
        page.events.pop("link_restored", None)
        dark = time.monotonic()
        link.black_out(3.0)
        lost = await page.wait(lambda: "link_lost" in page.events, 10)
        row["lost_after_s"] = None if lost is None else page.events["link_lost"] - dark
        back = dark + 3.0
        again = await page.wait(lambda: "link_restored" in page.events and page.flying(), 20)
        row["flying_again_s"] = None if again is None else again - back
        row["after"] = page.state.get("drone_state")  # "landed": its watchdog came first
    return row


@contextlib.asynccontextmanager
async def ardrone_rig(clock: WallClock, seed: int) -> AsyncIterator[tuple[DroneHandle, FaultyLink]]:
    """The AR.Drone emulator on the simulator, the relays in front, and its driver."""
    sim = SimDrone(clock=clock, paced=True)
    await sim.connect()
    emulator = ArdroneEmulator(sim, clock=clock, config=EmulatorConfig(port_base=0))
    await emulator.start()
    link, ports = await open_ardrone_link(emulator.ports, LinkFaults(), clock=clock, seed=seed)
    args = build_parser().parse_args(
        ["serve", "--drone", "ardrone", "--ardrone-host", "127.0.0.1",
         "--ardrone-port-base", str(ports.port_base)]
    )  # fmt: skip
    try:
        yield build_drone(args, clock), link
    finally:
        await link.close()
        await emulator.close()
        await sim.close()


@contextlib.asynccontextmanager
async def tello_rig(clock: WallClock, seed: int) -> AsyncIterator[tuple[DroneHandle, FaultyLink]]:
    """The Tello emulator on the simulator (as `emulate tello` runs it), the relays on
    its three channels, and its driver on free local ports."""
    sim = SimDrone(tello_sim_config(), clock=clock, paced=True)
    link = await open_tello_link(LinkFaults(), clock=clock, seed=seed)
    config = TelloEmulatorConfig(
        command_port=0, state_port=link.state_port, video_port=link.video_port
    )
    emulator = TelloEmulator(sim, clock=clock, config=config, truth=lambda: sim.last_truth)
    await emulator.start()
    command_port = link.relay_commands(("127.0.0.1", emulator.port))
    drone = TelloDrone(TelloAddress("127.0.0.1", command_port, 0, 0), clock=clock)
    try:
        yield DroneHandle(drone), link
    finally:
        await link.close()
        await emulator.close()


async def run_protocol(name: str, seconds: float, seed: int) -> list[dict[str, Any]]:
    clock = WallClock()
    rig = ardrone_rig if name == "AR.Drone" else tello_rig
    ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="links-") as data_dir:
        async with rig(clock, seed) as (handle, link):
            options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, Path(data_dir))
            server = asyncio.create_task(
                serve(handle, options, clock, out=io.StringIO(), on_ready=ready.set_result)
            )
            try:
                base = f"http://{urlsplit(await asyncio.wait_for(ready, 90)).netloc}"
                headers = {"Authorization": f"Bearer {TOKEN}"}
                async with (
                    aiohttp.ClientSession(headers=headers) as http,
                    http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws,
                ):
                    page = Page(ws)
                    listener = asyncio.create_task(page.listen())
                    await page.wait(lambda: page.state.get("drone_state") == "landed", 60)
                    await ws.send_json({"type": "button", "action": "takeoff"})
                    if await page.wait(page.flying, 60) is None:
                        raise SystemExit(f"the {name} did not take off")
                    for profile, faults in PROFILES:
                        row = await _profile(profile, faults, link, page, seconds)
                        row["protocol"] = name
                        rows.append(row)
                        _print_row(row)
                    link.set_faults(LinkFaults())
                    await ws.send_json({"type": "button", "action": "land"})
                    await page.wait(lambda: page.state.get("drone_state") == "landed", 30)
                    listener.cancel()
            finally:
                server.cancel()
                await asyncio.gather(server, return_exceptions=True)
    return rows


async def main_async(seconds: float, seed: int, drones: list[str]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for name in drones:
        rows += await run_protocol(name, seconds, seed)
    return rows


def _fmt(value: float | None, unit: str = "") -> str:
    return "-" if value is None else f"{value:.2f}{unit}"


def _print_row(row: dict[str, Any]) -> None:
    print(
        f"| {row['protocol']:<8} | {row['profile']:<12} | {row['commands_per_s']:6.1f} | "
        f"{row['delivered_pct']:5.1f}% | "
        f"{row['video_fps']:5.1f} | {_fmt(row.get('lost_after_s'), ' s'):>7} | "
        f"{_fmt(row.get('flying_again_s'), ' s'):>7} |"
        + (f" then {row['after']}" if row.get("after") not in (None, "hovering", "flying") else ""),
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="per profile (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="the relays' random seed")
    parser.add_argument(
        "--drone",
        choices=("ardrone", "tello", "both"),
        default="both",
        help="which emulator to fly (default both, the AR.Drone first)",
    )
    args = parser.parse_args()
    drones = {"ardrone": ["AR.Drone"], "tello": ["Tello"]}.get(args.drone, ["AR.Drone", "Tello"])
    print("| protocol | profile      | cmd/s  | of sent |  fps  | lost after | flying again |")
    print("|---|---|---|---|---|---|---|")
    asyncio.run(main_async(args.seconds, args.seed, drones))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
