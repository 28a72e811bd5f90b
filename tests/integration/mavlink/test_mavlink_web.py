"""`sketchpilot serve --drone mavlink`, end to end against the PX4 emulator through a
fault-injecting UDP relay: a denied arm reaches the page with the vehicle's reason; junk
and another system's traffic are counted and ignored at both ends; the web server takes
off, rides out a short black-out (PX4 holds, the driver takes OFFBOARD again) and flies
a stroke forward; when the link blacks out, the page
hears of the lost link within 3 s and the vehicle, its setpoints gone, holds."""

from __future__ import annotations

import asyncio
import io
import math
import socket
import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import aiohttp
import pytest

from page_rig import next_message
from sketchpilot.cli import build_parser
from sketchpilot.drone.factory import build_drone
from sketchpilot.drone.mavlink import MavlinkDrone, wire
from sketchpilot.drone.mavlink.wire import MAV, Flavour
from sketchpilot.netfault import FaultyLink, LinkFaults
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

pytestmark = pytest.mark.slow

TOKEN = "mavlink-web-token-0123456789"


async def until(check: Callable[[], bool], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not check():
        assert time.monotonic() < deadline, "timed out"
        await asyncio.sleep(0.05)


def test_serve_flies_px4_over_mavlink_shows_a_denied_arm_and_hears_of_a_lost_link(
    tmp_path: Path, emulated_vehicle: Callable[..., AbstractAsyncContextManager[Any]]
) -> None:
    async def scenario() -> None:
        async with (
            emulated_vehicle(Flavour.PX4, video=False) as rig,
            FaultyLink(LinkFaults(), clock=rig.clock) as link,
        ):
            relay = link.udp(("127.0.0.1", rig.emulator.local_port))
            args = build_parser().parse_args(
                ["serve", "--drone", "mavlink", "--mavlink", f"udpout://127.0.0.1:{relay.port}"]
            )
            handle = build_drone(args, rig.clock)
            assert isinstance(handle.drone, MavlinkDrone)
            options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, tmp_path)
            ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
            server = asyncio.create_task(
                serve(handle, options, rig.clock, out=io.StringIO(), on_ready=ready.set_result)
            )
            vehicle = rig.emulator.vehicle
            try:
                base = f"http://{urlsplit(await asyncio.wait_for(ready, 30)).netloc}"
                headers = {"Authorization": f"Bearer {TOKEN}"}
                async with (
                    aiohttp.ClientSession(headers=headers) as http,
                    http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws,
                ):
                    vehicle.arm_denied_reason = "Preflight Fail: Accel uncalibrated"
                    await ws.send_json({"type": "button", "action": "takeoff"})
                    refusal = await next_message(
                        ws, lambda m: m["type"] == "event" and m.get("code") == "rejected", 10
                    )
                    assert "Preflight Fail: Accel uncalibrated" in refusal["text"], refusal
                    assert not vehicle.armed

                    vehicle.arm_denied_reason = None
                    await ws.send_json({"type": "button", "action": "takeoff"})
                    while vehicle.mode_name != "OFFBOARD":
                        await asyncio.sleep(0.05)
                    # Junk and another vehicle's heartbeat, at the driver and at the vehicle.
                    drone = handle.drone
                    assert isinstance(drone, MavlinkDrone) and drone._endpoint is not None
                    intruder = wire.MavlinkCodec(42, 1).encode(
                        MAV.MAVLink_heartbeat_message(2, wire.MAV_AUTOPILOT_PX4, 129, 0, 4, 3)
                    )
                    # A kill meant for vehicle 9: this one must not stop its motors.
                    other_kill = wire.MavlinkCodec(255, 190).encode(
                        MAV.MAVLink_command_long_message(9, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0)
                    )
                    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as junk:
                        for port in (drone._endpoint.local_port, rig.emulator.local_port):
                            junk.sendto(b"\xfd\x09\x00\x00garbage", ("127.0.0.1", port))
                        junk.sendto(intruder, ("127.0.0.1", drone._endpoint.local_port))
                        junk.sendto(other_kill, ("127.0.0.1", rig.emulator.local_port))
                    await asyncio.sleep(0.2)
                    assert drone.session.malformed_frames >= 1
                    assert drone.session.foreign_messages >= 1 and drone.session.system_id == 1
                    assert vehicle.counters.malformed_frames >= 1
                    assert vehicle.counters.foreign_messages >= 1 and vehicle.armed
                    # A short black-out (under the 2.5 s heartbeat timeout): PX4 falls back to
                    # Hold when its setpoints stop for 1 s; the driver takes OFFBOARD again.
                    link.black_out(1.2)
                    await until(lambda: vehicle.mode_name == "AUTO.LOITER", 5)
                    await until(lambda: vehicle.mode_name == "OFFBOARD", 8)
                    assert drone.session.connected
                    start = rig.sim.last_truth.pose
                    points = [[0.5, 0.5], [0.5, 0.1]]
                    stroke = {"type": "stroke", "pad": "translate", "points": points}
                    await ws.send_json({**stroke, "phase": "start"})
                    for _ in range(15):  # hold it 1.5 s, refreshed as the page does
                        await asyncio.sleep(0.1)
                        await ws.send_json({**stroke, "phase": "move"})
                    await ws.send_json(
                        {"type": "stroke", "pad": "translate", "phase": "end", "points": []}
                    )
                    end = rig.sim.last_truth.pose
                    along = (end.x_m - start.x_m) * math.cos(start.yaw_rad) + (
                        end.y_m - start.y_m
                    ) * math.sin(start.yaw_rad)
                    assert along > 0.2, along

                    link.black_out(30.0)
                    silent = time.monotonic()
                    event = await next_message(
                        ws, lambda m: m["type"] == "event" and m.get("code") == "link_lost", 10
                    )
                    assert time.monotonic() - silent < 3.0
                    assert "heartbeats" in event["text"]
                    while vehicle.mode_name == "OFFBOARD":  # COM_OF_LOSS_T: 1 s
                        assert time.monotonic() - silent < 3.0
                        await asyncio.sleep(0.05)
                    assert vehicle.mode_name == "AUTO.LOITER" and vehicle.armed
                    state = await (await http.get(f"{base}/api/state")).json()
                    assert any("lost" in w.lower() for w in state["warnings"]), state
            finally:
                server.cancel()
                await asyncio.gather(server, return_exceptions=True)

    asyncio.run(asyncio.wait_for(scenario(), 90))
