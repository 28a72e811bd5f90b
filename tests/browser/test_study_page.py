"""A person's study in the page: `sketchpilot serve --study study2` in Chromium."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import expect, sync_playwright
from study_server import study_server
from test_web_page import CHROMIUM, CHROMIUM_FLAGS  # the same browser as the page's tests

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TOKEN = "study-page-token-7"


@pytest.fixture
def study_link(tmp_path: Path) -> Iterator[str]:
    """`serve` with study2 on the paced simulator, in a thread; yields the page link."""
    with study_server("study2", tmp_path, TOKEN) as link:
        yield link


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
