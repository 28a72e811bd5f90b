"""The page in Chromium flies PX4 and ArduPilot over MAVLink: `serve --drone mavlink`
(our driver) against `emulate px4|ardupilot` (the simulator behind MAVLink) on
loopback. Take off, a forward stroke on the translation pad, land (the vehicle in its
landing mode, coming down; the touchdown itself is the MAVSDK test's); the camera's
RTP video is decoded on the way."""

from __future__ import annotations

import asyncio
import contextlib
import io
import math
import re
import socket
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect
from test_web_page import browser  # noqa: F401  (the page tests' Chromium, a fixture)

from sketchpilot.clock import WallClock
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.mavlink import MavlinkConfig, MavlinkDrone, wire
from sketchpilot.drone.mavlink.wire import Flavour
from sketchpilot.drone.sim import SimDrone
from sketchpilot.sim.emulate.mavlink import EmulatorConfig, MavlinkEmulator, VehicleConfig
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TOKEN = "mavlink-browser-token-42"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class Station:
    """The emulated vehicle and `serve` with the MAVLink driver, in a thread's loop."""

    def __init__(self, flavour: Flavour, data_dir: Path) -> None:
        self.flavour = flavour
        self.link = ""
        self.sim: SimDrone | None = None
        self.emulator: MavlinkEmulator | None = None
        self.drone: MavlinkDrone | None = None
        self._data_dir = data_dir
        self._ready = threading.Event()
        self._loop = asyncio.new_event_loop()
        self._task: asyncio.Task[None] | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._task = self._loop.create_task(self._main())
        with contextlib.suppress(asyncio.CancelledError):
            self._loop.run_until_complete(self._task)
        self._ready.set()
        self._loop.close()

    async def _main(self) -> None:
        clock = WallClock()
        gcs_port, video_port = free_udp_port(), free_udp_port()
        self.sim = SimDrone(clock=clock, paced=True)
        await self.sim.connect()
        self.emulator = MavlinkEmulator(
            self.sim,
            clock=clock,
            vehicle=VehicleConfig(
                flavour=self.flavour, video_port=video_port, takeoff_altitude_m=1.0
            ),
            config=EmulatorConfig(local_port=0, out_port=gcs_port, video_port=video_port),
        )
        await self.emulator.start()
        self.drone = MavlinkDrone(MavlinkConfig(url=f"udpin://127.0.0.1:{gcs_port}"), clock=clock)
        options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, self._data_dir)

        def ready(link: str) -> None:
            self.link = link
            self._ready.set()

        try:
            await serve(DroneHandle(self.drone), options, clock, out=io.StringIO(), on_ready=ready)
        finally:
            await self.emulator.close()
            await self.sim.close()

    def __enter__(self) -> Station:
        self._thread.start()
        if not self._ready.wait(60) or not self.link:
            raise RuntimeError("the MAVLink station did not start")
        return self

    def __exit__(self, *exc: object) -> None:
        if self._task is not None:
            self._loop.call_soon_threadsafe(self._task.cancel)
        self._thread.join(30)

    def pose(self) -> Any:
        assert self.sim is not None and self.sim.last_truth is not None
        return self.sim.last_truth.pose

    def wait(self, check: Any, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not check():
            assert time.monotonic() < deadline, f"timed out ({self.flavour.value})"
            time.sleep(0.05)


def fly_a_forward_stroke(page: Page, station: Station) -> float:
    pad = page.locator("#pad-translate")
    pad.scroll_into_view_if_needed()
    box = pad.bounding_box()
    assert box is not None
    x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    start = station.pose()
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x0, y0 - 0.4 * box["height"], steps=8)
    page.wait_for_timeout(2000)
    end = station.pose()
    page.mouse.up()
    return (end.x_m - start.x_m) * math.cos(start.yaw_rad) + (end.y_m - start.y_m) * math.sin(
        start.yaw_rad
    )


@pytest.mark.parametrize("flavour", list(Flavour), ids=[f.value for f in Flavour])
def test_the_page_takes_off_flies_forward_and_lands_a_mavlink_vehicle(
    browser: Browser,  # noqa: F811  (the fixture imported above)
    flavour: Flavour,
    tmp_path: Path,
) -> None:
    with Station(flavour, tmp_path) as station:
        context = browser.new_context(viewport={"width": 1280, "height": 800}, bypass_csp=True)
        page = context.new_page()
        response = page.goto(station.link)
        assert response is not None and response.status == 200
        page.wait_for_function("window.sketchpilot && window.sketchpilot.page.state !== null")
        emulator, drone = station.emulator, station.drone
        assert emulator is not None and drone is not None
        page.click("#btn-takeoff")
        flying_mode = "OFFBOARD" if flavour is Flavour.PX4 else "GUIDED"
        station.wait(
            lambda: (
                emulator.vehicle.mode_name == flying_mode
                and emulator.vehicle.landed_state == wire.LANDED_IN_AIR
            ),  # the take-off is over
            20,
        )
        # And the driver flies it: the page says so (on a loaded machine it lags).
        expect(page.locator("#st-state")).to_have_text(
            re.compile("hovering|flying"), timeout=20_000
        )
        assert fly_a_forward_stroke(page, station) > 0.2  # 0.4 m/s asked for 2 s
        height_m = station.pose().z_m
        page.click("#btn-land")
        landing = "AUTO.LAND" if flavour is Flavour.PX4 else "LAND"
        station.wait(lambda: emulator.vehicle.mode_name == landing, 10)
        station.wait(lambda: station.pose().z_m < height_m - 0.3, 10)  # on its way down
        assert drone.decoder.decoded > 10 and drone.decoder.errors == 0
        context.close()
