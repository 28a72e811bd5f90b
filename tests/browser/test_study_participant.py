"""One participant through both conditions of a study in the page, in Chromium: the
desk seats them, the training counts down, each trial is judged, the joystick condition
flies with the on-screen sticks, and the ratings land in the study's results CSV."""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect, sync_playwright
from study_server import study_server
from test_web_page import CHROMIUM, CHROMIUM_FLAGS  # the same browser as the page's tests

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TOKEN = "study-participant-token-3"
# A short study: take off, then fly 0.8 m forward from the pad; a second of training.
HOP = """
name = "hop"
title = "Hop: take off and fly forward"
time_limit_s = 60.0
training_s = 1.0

[[conditions]]
name = "sui"
title = "Sketch interface"
interface = "sketch"

[[conditions]]
name = "joystick"
title = "Joystick"
interface = "joystick"
selection = false

[[targets]]
kind = "takeoff"
hold_s = 0.3

[[targets]]
kind = "waypoint"
label = "ahead"
x_m = -1.2
y_m = 0.0
radius_m = 0.35
hold_s = 0.0
"""


@pytest.fixture
def hop(tmp_path: Path) -> Iterator[tuple[str, Path]]:
    study_file = tmp_path / "hop.toml"
    study_file.write_text(HOP)
    with study_server(str(study_file), tmp_path, TOKEN) as link:
        yield link, tmp_path


def _rate(page: Page, difficulty: int, tlx: bool) -> None:
    form = page.locator(".study-rating")
    expect(form).to_be_visible(timeout=30_000)
    form.locator(f"input[name=difficulty][value='{difficulty}']").check()
    if tlx:
        form.locator(".study-tlx summary").click()
        form.locator(".study-tlx input[type=checkbox]").check()
        form.locator(".study-tlx input[name=effort]").fill("80")
    form.locator("button[type=submit]").click()


def _land_and_start(page: Page) -> None:
    page.click("#btn-land")
    expect(page.locator("#st-state")).to_have_text("landed", timeout=20_000)
    page.click(".study-start")
    expect(page.locator(".study-phase")).to_contain_text("trial", timeout=10_000)


def test_a_participant_flies_both_conditions_and_rates_them(hop: tuple[str, Path]) -> None:
    link, data = hop
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.goto(link)
            seat = page.locator(".study-seat")
            expect(seat).to_be_visible(timeout=15_000)
            seat.locator("input[name=participant]").fill("P01")
            seat.locator("button[type=submit]").click()
            # The first participant starts with the sketch interface (counterbalancing).
            expect(page.locator(".study-phase")).to_contain_text("training, Sketch interface")
            expect(page.locator(".study-training-left")).to_have_text(
                "Practice time is over", timeout=10_000
            )
            expect(page.locator("#pad-translate")).to_be_visible()
            _land_and_start(page)
            page.click("#btn-takeoff")
            expect(page.locator("#st-state")).to_have_text("hovering", timeout=20_000)
            pad = page.locator("#pad-translate").bounding_box()
            assert pad is not None
            cx, cy = pad["x"] + pad["width"] / 2, pad["y"] + pad["height"] / 2
            page.mouse.move(cx, cy)
            page.mouse.down()
            page.mouse.move(cx, cy - pad["height"] * 0.35, steps=5)
            expect(page.locator(".study-outcome")).to_contain_text("Done", timeout=40_000)
            page.mouse.up()
            _rate(page, 2, tlx=False)

            # The joystick condition: sticks instead of pads, the camera takes no box.
            expect(page.locator(".study-phase")).to_contain_text("training, Joystick")
            expect(page.locator(".twin-sticks")).to_be_visible()
            expect(page.locator("#pad-translate")).to_be_hidden()
            assert page.evaluate("document.body.classList.contains('study-joystick')")
            expect(page.locator(".study-training-left")).to_have_text(
                "Practice time is over", timeout=10_000
            )
            _land_and_start(page)
            page.click("#btn-takeoff")
            expect(page.locator("#st-state")).to_have_text("hovering", timeout=20_000)
            stick = page.locator(".twin-sticks .stick").nth(1).bounding_box()
            assert stick is not None
            sx, sy = stick["x"] + stick["width"] / 2, stick["y"] + stick["height"] / 2
            page.mouse.move(sx, sy)
            page.mouse.down()
            page.mouse.move(sx, sy - stick["height"] * 0.4, steps=5)  # forward
            expect(page.locator(".study-outcome")).to_contain_text("Done", timeout=40_000)
            page.mouse.up()
            _rate(page, 5, tlx=True)
            expect(page.locator(".study-seat")).to_contain_text("P01 has flown every condition")
        finally:
            browser.close()
    with open(data / "studies" / "hop" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["participant"], r["condition"], r["position"]) for r in rows] == [
        ("P01", "sui", "1"),
        ("P01", "joystick", "2"),
    ]
    assert [r["difficulty"] for r in rows] == ["2", "5"]
    assert rows[0]["tlx_effort"] == "" and rows[1]["tlx_effort"] == "80.0"
    assert all(r["targets_reached"] == "2" and r["completed"] == "True" for r in rows)
    logs = [data / r["log"] for r in rows]
    assert all(log.parent == data / "studies" / "hop" / "logs" and log.exists() for log in logs)
