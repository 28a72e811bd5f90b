"""The page in Chromium, against `sketchpilot serve` on the real simulator.

One server (paced simulator, wall clock, tracking on) and one browser serve every test
in this module.
"""

from __future__ import annotations

import asyncio
import io
import json
import math
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit
from urllib.request import Request, urlopen

import cv2
import numpy as np
import pytest
from playwright.sync_api import Browser, Page, sync_playwright

from sketchpilot.clock import WallClock
from sketchpilot.dataset.store import CollectionWriter
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.geometry import BoxPx
from sketchpilot.sim.config import SimConfig
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve
from sketchpilot.web.messages import TargetMsg, parse_client_message

pytestmark = [pytest.mark.browser, pytest.mark.slow]

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
TOKEN = "browser-test-token-42"
VECTORS = Path(__file__).parent.parent / "fixtures" / "web" / "sketch_vectors.json"


class Server:
    """`serve` on the paced simulator in a thread of its own, on an ephemeral port."""

    def __init__(self, data_dir: Path) -> None:
        self.link = ""
        self._ready = threading.Event()
        self._loop = asyncio.new_event_loop()
        self._task: asyncio.Task[int] | None = None
        self._error: BaseException | None = None
        self._data_dir = data_dir
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        clock = WallClock()
        drone = SimDrone(SimConfig(), clock=clock, paced=True)
        handle = DroneHandle(drone)
        options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, self._data_dir)

        def ready(link: str) -> None:
            self.link = link
            self._ready.set()

        self._task = self._loop.create_task(
            serve(handle, options, clock, out=io.StringIO(), on_ready=ready)
        )
        try:
            self._loop.run_until_complete(self._task)
        except BaseException as exc:
            self._error = exc
        finally:
            self._ready.set()
            self._loop.close()

    def start(self) -> None:
        self._thread.start()
        if not self._ready.wait(90) or not self.link:
            raise RuntimeError(f"the server did not start: {self._error!r}")

    def stop(self) -> None:
        if self._task is not None:
            self._loop.call_soon_threadsafe(self._task.cancel)
        self._thread.join(30)

    @property
    def data_dir(self) -> Path:
        return self._data_dir

    @property
    def base(self) -> str:
        parts = urlsplit(self.link)
        return f"{parts.scheme}://{parts.netloc}"

    def api_state(self) -> dict[str, Any]:
        request = Request(f"{self.base}/api/state", headers={"Authorization": f"Bearer {TOKEN}"})
        with urlopen(request, timeout=5) as response:
            state: dict[str, Any] = json.load(response)
        return state

    def wait_state(
        self, check: Callable[[dict[str, Any]], bool], timeout_s: float
    ) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while True:
            state = self.api_state()
            if check(state):
                return state
            if time.monotonic() > deadline:
                raise AssertionError(f"state never matched; last: {state}")
            time.sleep(0.1)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    running = Server(tmp_path_factory.mktemp("data"))
    running.start()
    try:
        yield running
    finally:
        running.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        try:
            yield launched
        finally:
            launched.close()


def open_page(browser: Browser, server: Server, width: int = 1280, height: int = 800) -> Page:
    # bypass_csp: Playwright evaluates its helpers as strings, which the page's
    # Content-Security-Policy (script-src 'self') rightly forbids.
    context = browser.new_context(viewport={"width": width, "height": height}, bypass_csp=True)
    page = context.new_page()
    response = page.goto(server.link)
    assert response is not None and response.status == 200
    page.wait_for_function("window.sketchpilot && window.sketchpilot.page.state !== null")
    return page


def drag_and_hold(page: Page, element_id: str, du: float, dv: float, hold_s: float) -> None:
    """Press at the pad's centre, move by (du, dv) pad sizes, hold, and keep the finger down."""
    pad = page.locator(f"#{element_id}")
    pad.scroll_into_view_if_needed()
    box = pad.bounding_box()
    assert box is not None
    x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x0 + du * box["width"], y0 + dv * box["height"], steps=8)
    page.wait_for_timeout(hold_s * 1000)


def forward_m(start: dict[str, Any], end: dict[str, Any]) -> float:
    """How far the drone went along its own heading at the start, in metres."""
    yaw = start["yaw_rad"]
    dx, dy = end["x_m"] - start["x_m"], end["y_m"] - start["y_m"]
    return dx * math.cos(yaw) + dy * math.sin(yaw)


def test_the_page_without_its_token_is_refused(browser: Browser, server: Server) -> None:
    context = browser.new_context()
    page = context.new_page()
    response = page.goto(f"{server.base}/")
    assert response is not None and response.status == 401
    assert "token" in page.inner_text("body")
    context.close()


def test_sketch_js_matches_the_shared_vectors(browser: Browser, server: Server) -> None:
    page = open_page(browser, server)
    vectors = json.loads(VECTORS.read_text())
    failures = page.evaluate(
        """async (vectors) => {
            const { strokeCommand } = await import("/static/js/sketch.js");
            const bad = [];
            for (const c of vectors.cases) {
                const got = strokeCommand(c.pad, c.start, c.end, c.speed_limit, vectors.dead_zone);
                for (const axis of ["roll", "pitch", "vz", "yaw_rate"]) {
                    if (Math.abs(got[axis] - c.expect[axis]) > 1e-9) bad.push(`${c.name}: ${axis}`);
                }
                if (c.direction !== null && got.direction !== c.direction) {
                    bad.push(`${c.name}: direction`);
                }
            }
            for (const c of vectors.errors) {
                try {
                    strokeCommand(c.pad, c.start, c.end, c.speed_limit, vectors.dead_zone);
                    bad.push(`${c.name}: accepted`);
                } catch (e) {
                    if (!(e instanceof RangeError)) bad.push(`${c.name}: ${e}`);
                }
            }
            return bad;
        }""",
        vectors,
    )
    assert failures == []
    page.context.close()


def test_messages_built_by_the_page_are_valid_for_the_server(
    browser: Browser, server: Server
) -> None:
    page = open_page(browser, server)
    built = page.evaluate(
        """async () => {
            const { messages } = await import("/static/js/socket.js");
            const { selectionFromPath } = await import("/static/js/camera.js");
            const circle = [];
            for (let k = 0; k <= 40; k++) {
                const a = (k / 40) * 2 * Math.PI;
                circle.push([200 + 50 * Math.cos(a), 150 + 30 * Math.sin(a)]);
            }
            return [
                messages.stroke("translate", "start", [[0.5, 0.5], [0.5, 0.2]]),
                messages.stroke("yaw", "end", []),
                messages.button("emergency"),
                messages.targetBox([10, 20, 30, 40]),
                messages.settings({ speed_limit: 0.3 }),
                messages.ping(12.5),
                messages.orbit("start", { direction: "left", speed_deg_s: 15 }),
                messages.orbit("stop"),
                messages.collect("start", { label: "soccer ball" }),
                messages.collect("stop"),
                selectionFromPath([[10, 10], [60, 20], [110, 70]]),
                selectionFromPath(circle),
            ].map((m) => JSON.stringify(m));
        }"""
    )
    parsed = [parse_client_message(text) for text in built]
    drag, circled = parsed[-2], parsed[-1]
    assert isinstance(drag, TargetMsg) and drag.box_px == BoxPx(10, 10, 100, 60)
    assert isinstance(circled, TargetMsg) and circled.points_px is not None
    box = circled.enclosing_box()
    assert (box.x, box.y, box.w, box.h) == pytest.approx((150, 120, 100, 60), abs=0.2)
    page.context.close()


def test_video_shows_frames_not_a_broken_image(browser: Browser, server: Server) -> None:
    page = open_page(browser, server)
    video = "document.getElementById('video')"
    page.wait_for_function(f"{video}.complete && {video}.naturalWidth > 0", timeout=15000)
    size = page.evaluate(f"[{video}.naturalWidth, {video}.naturalHeight]")
    camera = SimConfig().camera
    assert size == [camera.width_px, camera.height_px]
    page.context.close()


def test_the_gallery_draws_each_photos_box_and_offers_the_zip(
    browser: Browser, server: Server
) -> None:
    with CollectionWriter(server.data_dir, "gallery-test", jpeg_quality=80) as writer:
        for k in range(2):
            writer.add(
                np.full((360, 640, 3), 90, np.uint8),
                box_px=BoxPx(160, 90, 320, 90),  # a quarter in, half wide, a quarter high
                psr=30.0,
                capture_time_s=float(k),
                frame_id=k,
                label="test object",
            )
    page = open_page(browser, server)
    page.evaluate(
        """async () => {
            const { Gallery } = await import('/static/js/gallery.js');
            await new Gallery(document.getElementById('gallery')).load('gallery-test', 'k');
        }"""
    )
    boxes = page.locator("#gallery-grid .gallery-box")
    assert boxes.count() == 2
    style = boxes.first.evaluate("b => [b.style.left, b.style.top, b.style.width, b.style.height]")
    assert style == ["25%", "25%", "50%", "25%"]
    href = page.get_attribute("#gallery-zip", "href")
    # Relative to the page: /api/... for serve, /d/NAME/api/... for a drone of a fleet.
    assert href == "api/collections/gallery-test/zip"
    download = page.evaluate(
        "async (url) => { const r = await fetch(url); "
        "return [r.status, r.headers.get('content-type'), (await r.arrayBuffer()).byteLength]; }",
        href,
    )
    assert download[0] == 200 and download[1] == "application/zip" and download[2] > 1000
    page.context.close()


def test_the_gallery_marks_photos_left_out_of_the_3d_model_and_reports_a_failed_build(
    browser: Browser, server: Server
) -> None:
    with CollectionWriter(server.data_dir, "model-test", jpeg_quality=80) as writer:
        for k in range(2):
            writer.add(
                np.full((90, 160, 3), 60 + 60 * k, np.uint8),
                box_px=BoxPx(10, 10, 40, 30),
                psr=30.0,
                capture_time_s=float(k),
                frame_id=k,
                label="test object",
            )
    recon = writer.directory / "reconstruction"
    recon.mkdir()
    photos = [{"index": 1, "registered": False}, {"index": 2, "registered": True}]
    report = {"images": 2, "registered": 1, "points": 40, "total_s": 3.0, "photos": photos,
              "fit": {"residual_rms_m": 0.012}}  # fmt: skip
    (recon / "report.json").write_text(json.dumps(report))
    ok, png = cv2.imencode(".png", np.zeros((20, 40, 3), np.uint8))
    assert ok
    (recon / "preview.png").write_bytes(png.tobytes())
    page = open_page(browser, server)
    page.evaluate(
        """async () => {
            const { Gallery } = await import('/static/js/gallery.js');
            window.testGallery = new Gallery(document.getElementById('gallery'));
            await window.testGallery.load('model-test', 'k');
        }"""
    )
    page.wait_for_function("document.querySelector('#gallery-build-status').textContent")
    left_out = page.locator("#gallery-grid a.gallery-unregistered")
    page.wait_for_function("document.querySelectorAll('a.gallery-unregistered').length == 1")
    assert "#1" in left_out.inner_text() and "not in 3D" in left_out.inner_text()
    status = page.inner_text("#gallery-build-status")
    assert "1 of 2 photos, 40 points, placed in metres to 1.2 cm" in status
    assert page.is_visible("#gallery-model-preview") and page.is_visible("#gallery-model-zip")
    # Two photos are too few: the build runs on the server, fails, and says why.
    page.click("#gallery-build")
    page.wait_for_function(
        "document.querySelector('#gallery-build-status').textContent.startsWith('No 3D model')",
        timeout=60_000,
    )
    assert "at least 8" in page.inner_text("#gallery-build-status")
    assert not page.is_disabled("#gallery-build")
    page.context.close()


def test_take_off_sketch_forward_move_forward_release_and_hover(
    browser: Browser, server: Server
) -> None:
    pilot = open_page(browser, server)
    other = open_page(browser, server, width=390, height=844)
    pilot.click("#btn-takeoff")
    server.wait_state(lambda s: s["drone_state"] in ("flying", "hovering"), 20)
    server.wait_state(lambda s: s["sim_pose"]["z_m"] > 0.5, 20)
    before = server.api_state()["sim_pose"]

    drag_and_hold(pilot, "pad-translate", 0.0, -0.4, hold_s=2.0)
    during = server.api_state()
    assert forward_m(before, during["sim_pose"]) > 0.3
    assert during["command"][1] == pytest.approx(0.4)
    # The second browser sees the same state and who pilots, and is refused the pads.
    pilot_name = during["pilot"]["name"]
    other.wait_for_function(
        "(name) => document.getElementById('st-pilot').textContent.startsWith(name)", arg=pilot_name
    )
    assert pilot.inner_text("#st-pilot").startswith("you")
    pilot.wait_for_function(
        "() => document.getElementById('st-pilot').textContent.endsWith('2 online')"
    )
    drag_and_hold(other, "pad-yaw", 0.3, 0.0, hold_s=0.3)
    other.mouse.up()
    other.wait_for_selector(f"#messages >> text={pilot_name} is piloting")
    assert server.api_state()["command"][3] == 0.0

    pilot.mouse.up()
    server.wait_state(lambda s: s["command"] == [0.0, 0.0, 0.0, 0.0], 2)
    pilot.wait_for_timeout(2500)
    settled = server.api_state()["sim_pose"]
    pilot.wait_for_timeout(500)
    later = server.api_state()["sim_pose"]
    assert math.dist((settled["x_m"], settled["y_m"]), (later["x_m"], later["y_m"])) < 0.15

    # The second browser's stop is accepted while the first holds a stroke.
    drag_and_hold(pilot, "pad-translate", 0.0, -0.4, hold_s=0.5)
    assert server.api_state()["command"][1] > 0
    other.click("#btn-stop")
    stopped = server.wait_state(lambda s: s["stopped"], 2)
    assert stopped["command"] == [0.0, 0.0, 0.0, 0.0]
    pilot.wait_for_timeout(300)
    assert server.api_state()["command"] == [0.0, 0.0, 0.0, 0.0]
    # The pilot's page ended its held stroke at the stop: the finger must start anew.
    pilot.wait_for_function(
        "() => !document.getElementById('pad-translate').classList.contains('active')"
    )
    pilot.mouse.up()

    pilot.click("#btn-land")
    server.wait_state(lambda s: s["drone_state"] in ("landing", "landed"), 10)
    pilot.context.close()
    other.context.close()


def test_emergency_needs_a_hold_and_reset_recovers(browser: Browser, server: Server) -> None:
    page = open_page(browser, server)
    server.wait_state(lambda s: s["drone_state"] == "landed", 15)
    button = page.locator("#btn-emergency")
    button.click()  # a tap is not enough
    page.wait_for_selector("#messages >> text=Emergency cancelled")
    assert server.api_state()["drone_state"] == "landed"
    box = button.bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    server.wait_state(lambda s: s["drone_state"] == "emergency", 5)
    page.mouse.up()
    reset = "document.getElementById('btn-reset').classList.contains('btn-quiet')"
    page.wait_for_function(f"!{reset}")  # the next step stands out
    page.click("#btn-reset")
    server.wait_state(lambda s: s["drone_state"] == "landed", 10)
    page.wait_for_function(reset)
    page.context.close()


def test_page_fits_a_phone_and_a_laptop(browser: Browser, server: Server, tmp_path: Path) -> None:
    for width, height in ((390, 844), (1280, 800)):
        page = open_page(browser, server, width, height)
        page.wait_for_timeout(500)
        overflow = page.evaluate("document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 0, f"{width} px wide: the page scrolls sideways by {overflow} px"
        for element_id in (
            "camera",
            "pad-translate",
            "pad-yaw",
            "pad-altitude",
            "btn-takeoff",
            "btn-land",
            "btn-stop",
            "btn-go",
            "btn-emergency",
            "btn-reset",
            "speed-limit",
            "status",
        ):
            box = page.locator(f"#{element_id}").bounding_box()
            assert box is not None and box["width"] >= 20 and box["height"] >= 10, element_id
            assert box["x"] >= 0 and box["x"] + box["width"] <= width + 0.5, element_id
        shot = tmp_path / f"page-{width}.png"
        page.screenshot(path=str(shot), full_page=True)
        assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        page.context.close()


def test_the_speed_limit_slider_sets_the_limit_for_everyone(
    browser: Browser, server: Server
) -> None:
    page = open_page(browser, server)
    other = open_page(browser, server)
    page.locator("#speed-limit").fill("0.3")
    server.wait_state(lambda s: s["speed_limit"] == pytest.approx(0.3), 5)
    other.wait_for_function("document.getElementById('speed-value').textContent === '30%'")
    page.locator("#speed-limit").fill("0.5")
    server.wait_state(lambda s: s["speed_limit"] == pytest.approx(0.5), 5)
    page.context.close()
    other.context.close()


def test_a_finger_on_a_phone_flies_like_a_mouse(browser: Browser, server: Server) -> None:
    context = browser.new_context(
        viewport={"width": 390, "height": 844}, has_touch=True, is_mobile=True, bypass_csp=True
    )
    page = context.new_page()
    page.goto(server.link)
    page.wait_for_function("window.sketchpilot && window.sketchpilot.page.state !== null")
    pad = page.locator("#pad-altitude")
    pad.scroll_into_view_if_needed()
    box = pad.bounding_box()
    assert box is not None
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    touch = context.new_cdp_session(page)

    def finger(kind: str, dy: float = 0.0) -> None:
        points = [] if kind == "touchEnd" else [{"x": x, "y": y + dy, "id": 1}]
        touch.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": points})

    finger("touchStart")
    for k in range(1, 9):
        finger("touchMove", -0.05 * k * box["height"])
    # Up 40% of the strip: climb at 0.4 (under the 0.5 speed limit).
    held = server.wait_state(lambda s: s["command"][2] > 0.39, 3)
    assert held["command"][2] == pytest.approx(0.4, abs=0.01)
    page.wait_for_timeout(500)  # held still: the page's refreshes keep it alive
    assert server.api_state()["command"][2] == pytest.approx(0.4, abs=0.01)
    finger("touchEnd")
    server.wait_state(lambda s: s["command"] == [0.0, 0.0, 0.0, 0.0], 3)
    context.close()


def test_a_state_warning_is_one_message_while_listed_and_gone_once_not(
    browser: Browser, server: Server
) -> None:
    page = open_page(browser, server)
    shown = page.evaluate(
        """async () => {
            const { Notices } = await import("/static/js/notices.js");
            const box = document.body.appendChild(document.createElement("div"));
            const notices = new Notices(box);
            const texts = () => [...box.children].map((m) => `${m.className}|${m.textContent}`);
            const seen = [];
            // A search's countdown: one message whose text counts down.
            for (const left of [10, 9, 8]) {
                notices.showState([`Searching (${left} s left before manual flight).`]);
                seen.push(texts());
            }
            // An event first, then the same text among the warnings: the event's level.
            notices.show("info", "Orbit complete: 62 photos.");
            notices.showState(["Orbit complete: 62 photos.", "Stopped: press Go."]);
            seen.push(texts());
            // Go pressed: the state no longer lists the stop; its message goes 1.5 s later
            // (a warning listed on and off does not flicker).
            notices.showState(["Orbit complete: 62 photos."]);
            notices.showState(["Orbit complete: 62 photos.", "Stopped: press Go."]);
            notices.showState(["Orbit complete: 62 photos."]);
            seen.push(texts());
            await new Promise((done) => setTimeout(done, 1700));
            seen.push(texts());
            notices.showState([]);
            await new Promise((done) => setTimeout(done, 1700));
            seen.push(texts());
            return seen;
        }"""
    )
    assert shown[0] == ["message warning|Searching (10 s left before manual flight)."]
    assert shown[2] == ["message warning|Searching (8 s left before manual flight)."]
    # One message for the event's text, at the event's level; the search lingers a moment.
    assert [m for m in shown[3] if "Orbit complete" in m] == [
        "message info|Orbit complete: 62 photos."
    ]
    assert "message warning|Stopped: press Go." in shown[3]
    assert "message warning|Stopped: press Go." in shown[4]  # still there just after
    assert shown[5] == ["message info|Orbit complete: 62 photos."]
    assert shown[6] == []
    page.context.close()


def test_the_status_bar_keeps_its_height_whatever_its_fields_say(
    browser: Browser, server: Server
) -> None:
    # A pad that moves under a finger mid-stroke measures the stroke wrongly; and no field
    # but a long pilot name may be cut short.
    texts = [
        {"st-state": "flying", "st-pilot": "you · 1 online", "st-mode": "MANUAL"},
        {"st-state": "connecting…", "st-pilot": "nobody · 2 online", "st-link": "lost"},
        {
            "st-state": "EMERGENCY",
            "st-battery": "100%",
            "st-altitude": "10.00 m",
            "st-speed": "10.0 m/s",
            "st-mode": "TRACKING (stopped)",
            "st-pilot": "A very long pilot name indeed · 12 online",
            "st-link": "fair · 230 ms",
            "st-video": "30 fps · 999 ms",
        },
    ]
    for width in (390, 820, 1280):
        page = open_page(browser, server, width, 844)
        seen = page.evaluate(
            """(texts) => {
                const status = document.getElementById("status");
                const pad = document.getElementById("pad-translate");
                const seen = [];
                for (const set of texts) {
                    for (const [id, text] of Object.entries(set)) {
                        document.getElementById(id).textContent = text;
                    }
                    const cut = [...status.querySelectorAll(".field")]
                        .filter((f) => f.scrollWidth > f.clientWidth + 0.5)
                        .map((f) => f.dataset.field);
                    seen.push([status.offsetHeight, pad.getBoundingClientRect().top, cut]);
                }
                return seen;
            }""",
            texts,
        )
        assert len({(h, top) for h, top, _ in seen}) == 1, (width, seen)
        assert seen[0][2] == [] and seen[1][2] == [] and seen[2][2] == ["pilot"], (width, seen)
        progress = "document.getElementById('orbit-progress')"
        hidden = page.evaluate(f"getComputedStyle({progress}).display")
        assert hidden == "none", width  # no empty bar before an orbit
        page.context.close()


def test_a_stopped_orbit_is_not_shown_as_searching(browser: Browser, server: Server) -> None:
    page = open_page(browser, server)
    texts = page.evaluate(
        """async () => {
            const { orbitProgressText } = await import("/static/js/assist.js");
            const orbit = { phase: "searching", search_left_s: 8.2, turned_deg: 41,
                            angle_deg: 360, radius_m: 1.5 };
            return [orbitProgressText(orbit, null, false), orbitProgressText(orbit, null, true),
                    orbitProgressText(orbit, null, true, true)];
        }"""
    )
    assert texts[0] == "Searching for the object (9 s left) · 41° of 360° flown · radius 1.5 m"
    assert texts[1] == "Stopped: Go resumes the orbit · 41° of 360° flown · radius 1.5 m"
    assert texts[2].startswith("On the ground: Take off resumes the orbit · 41°")
    page.context.close()
