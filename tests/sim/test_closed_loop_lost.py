"""A target taken out of view, on the real simulator, the real web server and a browser's
WebSocket on loopback: LOST is entered, collection pauses, every browser hears of it."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from aiohttp import WSMsgType
from aiohttp.test_utils import TestClient, TestServer

from sketchpilot.clock import SimClock
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.station import StationParams, build_station
from sketchpilot.dataset.collector import CollectorParams, DatasetCollector
from sketchpilot.drone.sim import SimDrone
from sketchpilot.geometry import Pose
from sketchpilot.vision.factory import make_tracker
from sketchpilot.web.app import compose
from sketchpilot.web.auth import Auth

pytestmark = pytest.mark.slow

TOKEN = "closed-loop-token-0123456789"


async def collect_messages(ws: Any, into: list[dict[str, Any]]) -> None:
    async for msg in ws:
        if msg.type == WSMsgType.TEXT:
            into.append(json.loads(msg.data))


def test_a_target_taken_out_of_view_is_lost_collection_pauses_and_the_browser_is_told(
    tmp_path: Path,
) -> None:
    async def scenario() -> None:
        clock = SimClock()
        drone = SimDrone(clock=clock, paced=False)
        clock.set_advance(drone.advance_to)
        await drone.connect()
        ticker = asyncio.create_task(clock.run())
        rng = np.random.default_rng(7)
        collector = DatasetCollector(tmp_path, CollectorParams(rate_hz=2.0))
        core = build_station(
            drone,
            clock,
            StationParams(flight=FlightParams(lost_timeout_s=3.0, track_in_thread=False)),
            tracker_factory=lambda: make_tracker("default", rng),
            collector=collector,
        )
        flight = core.flight
        assert flight is not None
        station = compose(core, Auth(TOKEN))
        core.bus.subscribe(station.hub.hear)
        client = TestClient(TestServer(station.app, host="127.0.0.1", port=0))
        await client.start_server()
        messages: list[dict[str, Any]] = []
        try:
            ws = await client.ws_connect("/ws", headers={"Authorization": f"Bearer {TOKEN}"})
            reader = asyncio.create_task(collect_messages(ws, messages))
            await ws.send_json({"type": "button", "action": "takeoff"})
            await clock.sleep(5.0)
            ball = drone.last_truth.object("ball") if drone.last_truth else None
            assert ball is not None and ball.box_px is not None
            await ws.send_json({"type": "target", "box_px": ball.box_px.as_list()})
            await ws.send_json(
                {"type": "collect", "action": "start", "label": "soccer ball", "name": "ball"}
            )
            await clock.sleep(3.0)
            assert flight.mode.name == "TRACKING"
            kept_tracking = collector.status().count
            assert kept_tracking >= 3

            # Take the ball out of view: the drone suddenly faces the other way.
            pose = drone.last_truth.pose if drone.last_truth else None
            assert pose is not None
            await drone.reset(Pose(pose.x_m, pose.y_m, pose.z_m, pose.yaw_rad + math.pi))
            await clock.sleep(1.0)
            assert flight.mode.name == "LOST"
            kept_at_loss = collector.status().count
            await clock.sleep(1.5)
            assert collector.status().count == kept_at_loss  # paused while lost
            lost_states = [m for m in messages if m["type"] == "state" and m["mode"] == "LOST"]
            assert lost_states, "no state message with mode LOST reached the browser"
            warnings = " ".join(lost_states[-1]["warnings"])
            assert "Target lost" in warnings and "Collection paused" in warnings
            events = [m for m in messages if m["type"] == "event"]
            assert any("lost" in m["text"].lower() for m in events)
            # After the search time it gives up and hands the drone back to the pilot.
            await clock.sleep(2.5)
            assert flight.mode.name == "MANUAL"
            assert any(m["type"] == "state" and m["mode"] == "MANUAL" for m in messages[-20:])
            await ws.close()
            reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reader
        finally:
            await client.close()
            ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await ticker
            await flight.aclose()
            await drone.close()

    asyncio.run(asyncio.wait_for(scenario(), timeout=100))
