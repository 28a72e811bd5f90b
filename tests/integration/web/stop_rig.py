"""A real server on loopback with real semi-autonomous flight behind it, for the safety
tests: `Flight` (modes, autopilot, distance guard) on a `FakeDrone` that integrates what
it is sent, with a tracker that reports whatever box the test tells it to (so that the
test decides what "the tracker says", and the flown command and the pose judge).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from aiohttp import WSMsgType, web
from aiohttp.test_utils import TestClient, TestServer

from sketchpilot.clock import FakeClock
from sketchpilot.command import Command
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.flight import Flight
from sketchpilot.control.station import Station
from sketchpilot.dataset.collector import DatasetCollector
from sketchpilot.events import EventBus
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.tracker import TrackResult
from sketchpilot.web.app import compose
from sketchpilot.web.auth import Auth
from sketchpilot.web.hub import Hub
from sketchpilot.web.session import HubParams
from web_fakes import FakeDrone

TOKEN = "stop-rig-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
TICK_S = 0.01


class SayingTracker:
    """Reports the box it was initialised on, or `says` once the test sets it."""

    def __init__(self) -> None:
        self.says: BoxPx | None = None
        self.sure = True  # False: it says it lost the target
        self._box: BoxPx | None = None

    def init(self, image: npt.NDArray[np.uint8], box_px: BoxPx) -> TrackResult:
        self._box = box_px
        return TrackResult(box_px, 30.0, True, (box_px.cx, box_px.cy))

    def update(self, image: npt.NDArray[np.uint8]) -> TrackResult:
        box = self.says or self._box
        assert box is not None
        return TrackResult(box, 30.0 if self.sure else 3.0, self.sure, (box.cx, box.cy))


@dataclass
class StopRig:
    client: TestClient[web.Request, web.Application]
    clock: FakeClock
    drone: FakeDrone
    hub: Hub
    flight: Flight
    tracker: SayingTracker
    # Every command the drone was sent at each 10 ms step of `fly`, with its time.
    flown: list[tuple[float, Command]] = field(default_factory=list)

    async def ws(self) -> Any:
        ws = await self.client.ws_connect("/ws", headers=AUTH)
        await receive(ws, "hello")
        return ws

    async def fly(self, seconds: float) -> None:
        """Advance time in 10 ms steps: the loop ticks, the drone moves and sends a frame."""
        for _ in range(max(1, round(seconds / TICK_S))):
            self.clock.advance(TICK_S)
            for _ in range(4):
                await asyncio.sleep(0)
            self.drone.step(TICK_S)
            for _ in range(4):
                await asyncio.sleep(0)
            self.flown.append((self.clock.now_s(), self.drone.command))

    def flown_since(self, start_s: float) -> list[Command]:
        return [c for t, c in self.flown if t > start_s]


@contextlib.asynccontextmanager
async def stop_rig(
    params: HubParams | None = None, auth: Auth | None = None, data_dir: Path | None = None
) -> AsyncIterator[StopRig]:
    clock = FakeClock(50.0)
    drone = FakeDrone(clock)
    await drone.connect()
    tracker = SayingTracker()
    # With a data folder, the flight collects photos into it too.
    collector = None if data_dir is None else DatasetCollector(data_dir)
    flight = Flight(lambda: tracker, clock, collector=collector)
    core = Station(drone, clock, Arbiter(), EventBus(), flight=flight)
    station = compose(
        core,
        auth or Auth(TOKEN),
        params=params,
        data_dir=data_dir,
    )
    client = TestClient(TestServer(station.app, host="127.0.0.1", port=0))
    await client.start_server()
    try:
        rig = StopRig(client, clock, drone, station.hub, flight, tracker)
        await rig.fly(0.05)  # the flight has seen a frame: selections can be tracked
        yield rig
    finally:
        await client.close()
        await drone.close()


def run(
    scenario: Callable[[StopRig], Any],
    params: HubParams | None = None,
    auth: Auth | None = None,
    data_dir: Path | None = None,
) -> None:
    async def main() -> None:
        async with stop_rig(params, auth, data_dir) as rig:
            await asyncio.wait_for(scenario(rig), timeout=30)

    asyncio.run(main())


async def receive(
    ws: Any, kind: str, where: Callable[[dict[str, Any]], bool] = lambda m: True
) -> dict[str, Any]:
    """The next message of type `kind` that satisfies `where` (others are skipped)."""
    while True:
        msg = await asyncio.wait_for(ws.receive(), timeout=5)
        assert msg.type == WSMsgType.TEXT, msg
        obj: dict[str, Any] = json.loads(msg.data)
        if obj["type"] == kind and where(obj):
            return obj


async def answered(ws: Any) -> None:
    """Wait until the server has handled everything `ws` sent before (a ping's pong)."""
    await ws.send_json({"type": "ping", "t_ms": 7.0})
    await receive(ws, "pong", lambda m: m["t_ms"] == 7.0)


def stroke(pad: str, phase: str, points: list[list[float]] | None = None) -> dict[str, Any]:
    return {"type": "stroke", "pad": pad, "phase": phase, "points": points or []}


FORWARD = [[0.5, 0.5], [0.5, 0.2]]
# Off-centre on the 320 x 180 camera: the autopilot turns (and climbs) towards it.
OFF_CENTRE_BOX = [220.0, 40.0, 40.0, 40.0]
