"""A person's study in the page: `sketchpilot serve --study study2` in Chromium."""

from __future__ import annotations

import asyncio
import io
import re
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import expect, sync_playwright
from test_web_page import CHROMIUM, CHROMIUM_FLAGS  # the same browser as the page's tests

from sketchpilot.clock import WallClock
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.studies.cli import quick_config
from sketchpilot.studies.hookup import hook_up_study
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TOKEN = "study-page-token-7"


@pytest.fixture
def study_link(tmp_path: Path) -> Iterator[str]:
    """`serve` with study2 on the paced simulator, in a thread; yields the page link."""
    loop = asyncio.new_event_loop()
    ready = threading.Event()
    found: list[str] = []
    task: list[asyncio.Task[int]] = []

    def run() -> None:
        asyncio.set_event_loop(loop)
        clock = WallClock()
        drone = SimDrone(quick_config(), clock=clock, paced=True)
        study = hook_up_study("study2", drone, clock, tmp_path)
        options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, tmp_path)

        def on_ready(link: str) -> None:
            found.append(link)
            ready.set()

        task.append(loop.create_task(serve(
            DroneHandle(drone, lambda: drone.last_truth), options, clock, out=io.StringIO(),
            on_ready=on_ready, flight_logger=study.flight_logger, tasks=study.tasks,
            routes=study.routes,
        )))  # fmt: skip
        try:
            loop.run_until_complete(task[0])
        except BaseException:  # cancelled at the end of the test
            pass
        finally:
            ready.set()
            loop.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(90) and found, "the server did not start"
    yield found[0]
    loop.call_soon_threadsafe(task[0].cancel)
    thread.join(30)


def test_the_study_panel_shows_the_task_and_starts_the_clock_at_take_off(study_link: str) -> None:
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page()
            page.goto(study_link)
            panel = page.locator(".study-panel")
            expect(panel).to_be_visible(timeout=15_000)
            expect(panel.locator(".study-title")).to_have_text(
                "Navigation: fire alarm, ball, back to the start"
            )
            expect(panel.locator(".study-task")).to_contain_text("fire alarm")
            expect(panel.locator(".study-clock")).to_have_text("3:00 (starts at take-off)")
            expect(panel.locator(".study-targets li")).to_have_count(3)
            expect(panel.locator(".study-targets li").first).to_have_class("study-now")
            page.click("#btn-takeoff")
            expect(panel.locator(".study-clock")).to_have_text(
                re.compile(r"^0:0\d / 3:00$"), timeout=15_000
            )
        finally:
            browser.close()
