"""The README's first flight, as a first-time user does it in Chromium: take off from the
start pad, draw a box around the soccer ball on the video, type "soccer ball", press
Collect photos, press Orbit, and wait. Then `sketchpilot dataset stats` judges the
collection: at least 30 photos, view coverage at least 0.9, and no crash.

The server is `sketchpilot serve` itself, on the stepped simulator and a `SimClock`, so
a minute of flight takes seconds; the simulator's time stands still while the browser
acts (as a study's scripted pilot does), so each run repeats for its seed. The camera
is the quick one (320 x 180 at 15 fps, `sketchpilot study run --quick`) with sensor
noise, seeded.

The suite flies it in the obstacle scene (`serve --sim-scene obstacle`): a vase beside
the ball hides it for a moment a quarter of the way round; the search must find it
again and the orbit go on. That is the open room's flight and more, so the open room's
case (`SKETCHPILOT_FIRST_FLIGHT_OPEN=1`) runs from `bench/first_flight.py --browser`.
The suite also flies the open room with a gust that turns the drone 70 degrees away
from the ball a third of the way round: the drone searches for the ball, finds it
again and goes on.

`SKETCHPILOT_FIRST_FLIGHT_SEEDS=0,1,2,3` flies more seeds (`bench/first_flight.py` does);
each run prints its photos, coverage, times and the sides not photographed.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import io
import json
import math
import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from urllib.request import Request, urlopen

import pytest
from playwright.sync_api import Browser, Page, sync_playwright
from test_web_page import CHROMIUM, CHROMIUM_FLAGS  # the same browser as the page's tests

from sketchpilot.cli import main
from sketchpilot.clock import SimClock
from sketchpilot.dataset.stats import COVERAGE_BINS, azimuth_bin
from sketchpilot.dataset.store import read_collection
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.geometry import Pose
from sketchpilot.sim.config import CameraParams, SimConfig
from sketchpilot.sim.scenes import Scene, scene_world
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TOKEN = "first-flight-token-5"
# One seed in the suite (each run is about half a minute); bench/first_flight.py flies more.
SEEDS = [int(s) for s in os.environ.get("SKETCHPILOT_FIRST_FLIGHT_SEEDS", "0").split(",")]
FIGURES = os.environ.get("SKETCHPILOT_FIRST_FLIGHT_FIGURES")  # a file to append JSON lines to
ORBIT_LIMIT_S = 150.0  # simulated seconds from Orbit to the end
TAKEOFF_S = 4.0  # simulated seconds from Take off to the selection


def room(obstacle: bool) -> SimConfig:
    """The default room and the quick camera with sensor noise; with the obstacle scene's
    vase beside the ball (`serve --sim-scene obstacle`: the orbit passes behind it a
    quarter of the way round, and the ball is hidden for about 20 degrees)."""
    camera = dataclasses.replace(
        CameraParams.load(), width_px=320, height_px=180, fps=15.0, image_noise_std=3.0
    )
    return SimConfig(camera=camera, world=scene_world(Scene.OBSTACLE if obstacle else Scene.LAB))


class SteppedServer:
    """`serve` on the stepped simulator in a thread; time moves only while `running`."""

    def __init__(self, config: SimConfig, seed: int, data_dir: Path) -> None:
        self.config = dataclasses.replace(config, seed=seed)
        self.seed = seed
        self.data_dir = data_dir
        self.link = ""
        self.crashes = 0
        self.drone: SimDrone | None = None
        self._loop = asyncio.new_event_loop()
        self._gate: asyncio.Event | None = None
        self._until_s = math.inf  # simulated time stands still past this
        self._held = threading.Event()  # ... and it was reached
        self._ready = threading.Event()
        self._task: asyncio.Task[Any] | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._task = self._loop.create_task(self._main())
        with contextlib.suppress(BaseException):
            self._loop.run_until_complete(self._task)
        self._ready.set()
        self._loop.close()

    async def _main(self) -> None:
        clock = SimClock()
        drone = SimDrone(self.config, clock=clock, paced=False)
        self.drone = drone
        gate = self._gate = asyncio.Event()

        async def advance(t_s: float) -> None:
            # The browser is acting, or the time asked for is reached: time stands still
            # (at the same simulated moment whatever the machine's load, so a seed repeats).
            while not gate.is_set() or t_s > self._until_s:
                if gate.is_set():
                    gate.clear()
                    self._held.set()
                await gate.wait()
            await drone.advance_to(t_s)

        clock.set_advance(advance)

        async def watch_crashes() -> None:
            last = None
            async for telemetry in drone.telemetry():
                if telemetry.state is DroneState.CRASHED and last is not DroneState.CRASHED:
                    self.crashes += 1
                last = telemetry.state

        def ready(link: str) -> None:
            self.link = link
            self._ready.set()

        options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, self.data_dir)
        ticker = asyncio.create_task(clock.run())
        try:
            await serve(
                DroneHandle(drone),
                options,
                clock,
                out=io.StringIO(),
                on_ready=ready,
                tasks=[("crash watch", watch_crashes)],
                tracker_seed=self.seed,
            )
        finally:
            ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await ticker

    def start(self) -> None:
        self._thread.start()
        if not self._ready.wait(120) or not self.link:
            raise RuntimeError("the server did not start")

    def stop(self) -> None:
        self.running(True)  # let the landing happen
        if self._task is not None:
            self._loop.call_soon_threadsafe(self._task.cancel)
        self._thread.join(60)

    def running(self, on: bool, until_s: float = math.inf) -> None:
        """Let time run (up to until_s, simulated), or stop it."""
        gate = self._gate
        assert gate is not None

        self._held.clear()

        def switch() -> None:
            self._until_s = until_s
            if on:
                gate.set()
            else:
                gate.clear()

        self._loop.call_soon_threadsafe(switch)

    def gust(self, turn_rad: float) -> None:
        """Turn the hovering drone on the spot (time stands still meanwhile)."""
        drone = self.drone
        assert drone is not None and drone.last_truth is not None
        pose = drone.last_truth.pose
        turned = Pose(pose.x_m, pose.y_m, pose.z_m, pose.yaw_rad + turn_rad)
        asyncio.run_coroutine_threadsafe(drone.reset(turned), self._loop).result(30)

    def state(self) -> dict[str, Any]:
        base = self.link.split("/?")[0]
        request = Request(f"{base}/api/state", headers={"Authorization": f"Bearer {TOKEN}"})
        with urlopen(request, timeout=10) as response:
            state: dict[str, Any] = json.load(response)
        return state

    def fly_until(
        self, check: Callable[[dict[str, Any]], bool], sim_s: float, wall_s: float = 240.0
    ) -> dict[str, Any]:
        """Let time run until `check(state)` or `sim_s` simulated seconds; then hold.
        Where `check` never holds, time stops at exactly sim_s on."""
        start = self.state()["time_s"]
        deadline = time.monotonic() + wall_s
        self.running(True, start + sim_s)
        try:
            while True:
                state = self.state()
                if check(state) or self._held.is_set():
                    return state
                if time.monotonic() > deadline:
                    raise AssertionError(f"{wall_s:g} s went by; last state: {state}")
                time.sleep(0.05)
        finally:
            self.running(False)


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        try:
            yield launched
        finally:
            launched.close()


def draw_box_around_the_ball(page: Page, server: SteppedServer) -> list[float]:
    """Drag a box on the video where the simulator says the ball is, as a person would."""
    assert server.drone is not None and server.drone.last_truth is not None
    ball = server.drone.last_truth.object("ball")
    assert ball.visible and ball.box_px is not None, "the ball is not in view from the pad"
    camera = server.config.camera
    canvas = page.locator("#camera")
    canvas.scroll_into_view_if_needed()
    area = canvas.bounding_box()
    assert area is not None
    sx, sy = area["width"] / camera.width_px, area["height"] / camera.height_px
    box = ball.box_px
    x0, y0 = area["x"] + box.x * sx, area["y"] + box.y * sy
    x1, y1 = area["x"] + box.x_max * sx, area["y"] + box.y_max * sy
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x1, y1, steps=10)
    page.mouse.up()
    return box.as_list()


def first_flight(
    browser: Browser, server: SteppedServer, capsys: Any, gust_at_deg: float | None = None
) -> dict[str, Any]:
    """The README's first flight; returns its figures. gust_at_deg: when the orbit has
    gone this far round, a gust turns the drone 70 degrees away from the ball."""
    context = browser.new_context(viewport={"width": 1280, "height": 800}, bypass_csp=True)
    page = context.new_page()
    page.goto(server.link, wait_until="domcontentloaded")  # no frames while time stands still
    page.wait_for_function("window.sketchpilot && window.sketchpilot.page.state !== null")
    # The page shows the newest few messages: keep every one it showed, to read later.
    page.evaluate(
        """() => {
            window.seenMessages = [];
            window.shownTwice = [];
            const box = document.getElementById("messages");
            new MutationObserver(() => {
                const now = [];
                for (const m of box.querySelectorAll(".message")) {
                    if (!window.seenMessages.includes(m.textContent)) {
                        window.seenMessages.push(m.textContent);
                    }
                    if (now.includes(m.textContent)) window.shownTwice.push(m.textContent);
                    now.push(m.textContent);
                }
            }).observe(box, { childList: true, subtree: true, characterData: true });
        }"""
    )
    page.click("#btn-takeoff")
    # Take off and settle in the hover for a set time (not until the page says so: the
    # ball is then selected at the same simulated moment in every run of a seed).
    hover = server.fly_until(lambda s: False, TAKEOFF_S)
    assert hover["drone_state"] in ("hovering", "flying"), hover["drone_state"]
    draw_box_around_the_ball(page, server)
    page.wait_for_function("window.sketchpilot.page.state.mode === 'TRACKING'", timeout=10_000)
    page.fill("#collect-label", "soccer ball")
    page.click("#btn-collect")
    page.wait_for_function("window.sketchpilot.page.state.collection?.active === true")
    page.click("#btn-orbit")
    page.wait_for_function("window.sketchpilot.page.state.mode === 'ORBIT'", timeout=10_000)
    started = server.state()
    wall = time.monotonic()
    modes: set[str] = set()

    def over(state: dict[str, Any]) -> bool:
        modes.add(state["mode"])
        return state["mode"] in ("TRACKING", "MANUAL") or state["drone_state"] == "crashed"

    if gust_at_deg is not None:

        def far_enough(state: dict[str, Any]) -> bool:
            orbit = state["orbit"]
            return over(state) or (orbit is not None and orbit["turned_deg"] >= gust_at_deg)

        server.fly_until(far_enough, ORBIT_LIMIT_S)
        server.gust(math.radians(70.0))
    end = server.fly_until(over, ORBIT_LIMIT_S)
    wall_s = time.monotonic() - wall
    page.wait_for_function(
        "document.getElementById('orbit-text').textContent.includes('view coverage')"
    )
    progress = page.inner_text("#orbit-text")
    messages = "\n".join(page.evaluate("window.seenMessages"))
    shown_twice = sorted(set(page.evaluate("window.shownTwice")))
    page.click("#btn-collect")  # stop collecting: writes the COCO file
    page.wait_for_function("window.sketchpilot.page.state.collection?.active === false")
    directory = end["collection"]["directory"]
    capsys.readouterr()
    assert main(["dataset", "stats", directory, "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    views = {s.view_azimuth_rad for s in read_collection(Path(directory)).samples}
    covered = {azimuth_bin(a) for a in views if a is not None}
    missing = [10 * b for b in range(COVERAGE_BINS) if b not in covered]
    context.close()
    return {
        "seed": server.seed,
        "photos": stats["images"],
        "coverage": stats["coverage"],
        "crashes": server.crashes,
        "orbit_sim_s": round(end["time_s"] - started["time_s"], 1),
        "orbit_wall_s": round(wall_s, 1),
        "end_mode": end["mode"],
        "searched": "LOST" in modes,
        "missing_deg": missing,  # the 10-degree sides with no photo (their first degree)
        "progress": progress,
        "messages": messages,
        "shown_twice": shown_twice,  # texts on the page twice at once (one notice, two keys)
    }


def report(case: str, figures: dict[str, Any]) -> None:
    line = {"case": case, **figures}
    print(json.dumps(line))
    if FIGURES:
        with open(FIGURES, "a") as out:
            out.write(json.dumps(line) + "\n")


def check(figures: dict[str, Any], *, completed: bool = True) -> None:
    assert figures["crashes"] == 0
    assert figures["shown_twice"] == [], figures["shown_twice"]
    if completed:
        assert figures["end_mode"] == "TRACKING", figures["messages"]
    assert figures["photos"] >= 30
    assert figures["coverage"] >= 0.9
    assert "photographed all round" in figures["progress"]
    assert not math.isnan(figures["orbit_sim_s"])


def fly(
    browser: Browser,
    tmp_path: Path,
    capsys: Any,
    seed: int,
    *,
    obstacle: bool = False,
    gust_at_deg: float | None = None,
) -> dict[str, Any]:
    """The first flight on a stepped server of its own, started and stopped here."""
    server = SteppedServer(room(obstacle=obstacle), seed, tmp_path)
    server.start()
    try:
        return first_flight(browser, server, capsys, gust_at_deg=gust_at_deg)
    finally:
        server.stop()


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.skipif(
    os.environ.get("SKETCHPILOT_FIRST_FLIGHT_OPEN") != "1",
    reason="bench/first_flight.py --browser runs it (the suite's case past the vase flies "
    "the same first flight, and more)",
)
def test_the_first_flight_photographs_the_ball_all_round(
    browser: Browser, tmp_path: Path, capsys: Any, seed: int
) -> None:
    figures = fly(browser, tmp_path, capsys, seed)
    report("open room", figures)
    check(figures)


@pytest.mark.parametrize("seed", SEEDS)
def test_the_first_flight_past_a_vase_that_hides_the_ball_searches_and_finds_it_again(
    browser: Browser, tmp_path: Path, capsys: Any, seed: int
) -> None:
    figures = fly(browser, tmp_path, capsys, seed, obstacle=True)
    report("vase", figures)
    assert figures["searched"], "the vase never hid the ball: the test proves nothing"
    assert "Found the target again" in figures["messages"]
    check(figures)


def test_a_ball_lost_from_view_mid_orbit_is_searched_for_found_again_and_the_orbit_goes_on(
    browser: Browser, tmp_path: Path, capsys: Any
) -> None:
    figures = fly(browser, tmp_path, capsys, SEEDS[0], gust_at_deg=120.0)
    report("gust mid-orbit", figures)
    assert figures["searched"], "the ball never went out of sight: the test proves nothing"
    assert "Found the target again" in figures["messages"]
    # What the job needs; the orbit may still end in a later search (reported).
    check(figures, completed=False)
