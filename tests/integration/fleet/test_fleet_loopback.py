"""A fleet on loopback: a ground station (a real Zenoh router) and two drone nodes,
each its own process on the simulator's quick camera; Chromium on the ground
station's page; a third-party Zenoh program on the bus.

The tests share the processes and run in order: the bus program flies d2 and lands
it, the page flies d1 while d2 hovers, bad input is dropped, d2 dies, the ground
station restarts.
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.error import HTTPError
from urllib.request import Request, urlopen

import numpy as np
import pytest
import zenoh
from fleet_procs import TOKEN, Fleet
from playwright.sync_api import Browser, Page, sync_playwright

from sketchpilot.dataset.store import CollectionWriter
from sketchpilot.geometry import BoxPx

pytestmark = [pytest.mark.slow, pytest.mark.browser]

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
SCRIPT = Path(__file__).parent / "ros_script.py"


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Fleet]:
    running = Fleet(tmp_path_factory.mktemp("fleet"))
    try:
        running.start_ground()
        running.wait(lambda: running.links() == {} and _healthy(running), 60, "ground station up")
        _seed_collection(running.tmp / "d1")
        # Both nodes start after the ground station: they appear in its list.
        running.start_node("d1")
        running.start_node("d2")
        running.wait(
            lambda: running.links() == {"d1": "ok", "d2": "ok"}, 90, "both drones listed, link ok"
        )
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


def _seed_collection(data_dir: Path) -> None:
    """Two photos in d1's data folder, as a collection flight would leave them."""
    with CollectionWriter(data_dir, "seeded", jpeg_quality=80) as writer:
        for k in range(2):
            writer.add(
                np.full((180, 320, 3), 90, np.uint8),
                box_px=BoxPx(80, 45, 160, 45),
                psr=30.0,
                capture_time_s=float(k),
                frame_id=k,
                label="test object",
            )


def _bus(fleet: Fleet) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([fleet.endpoint]))
    return zenoh.open(config)


def _healthy(fleet: Fleet) -> bool:
    try:
        fleet.get("/api/fleet")
        return True
    except OSError:
        return False


def _pose(fleet: Fleet, name: str) -> dict[str, Any]:
    pose: dict[str, Any] = fleet.state(name)["sim_pose"]
    return pose


def _forward_m(start: dict[str, Any], end: dict[str, Any]) -> float:
    yaw = start["yaw_rad"]
    return (end["x_m"] - start["x_m"]) * math.cos(yaw) + (end["y_m"] - start["y_m"]) * math.sin(yaw)


def _open(browser: Browser, url: str) -> Page:
    context = browser.new_context(viewport={"width": 1280, "height": 800}, bypass_csp=True)
    page = context.new_page()
    response = page.goto(url)
    assert response is not None and response.status == 200
    return page


def _tile_link(page: Page, name: str) -> str:
    return page.locator(f'article[data-drone="{name}"] .link').inner_text()


def test_a_plain_zenoh_program_sees_the_camera_and_flies_the_drone_with_cmd_vel(
    fleet: Fleet,
) -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), fleet.endpoint, "d2"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["images_ok"] and result["jpeg"] and result["images"] >= 3
    assert 0 < result["jpeg_bytes"] < 64 * 1024
    assert result["airborne"] and result["landed"]
    assert result["forward_m"] > 0.2
    # The simulator's ground truth agrees: d2 is back on the ground, d1 never moved.
    fleet.wait(lambda: fleet.state("d2")["drone_state"] == "landed", 20, "d2 landed")
    assert fleet.state("d1")["drone_state"] == "landed"


def test_the_page_lists_both_and_flies_one_forward_while_the_other_hovers(
    fleet: Fleet, browser: Browser
) -> None:
    overview = _open(browser, fleet.link)
    overview.wait_for_selector('article[data-drone="d1"]')
    overview.wait_for_selector('article[data-drone="d2"]')
    assert _tile_link(overview, "d1") == "ok" and _tile_link(overview, "d2") == "ok"
    # d2 takes off from its own page and hovers; d1 from its page, and is flown.
    other = _open(browser, f"{fleet.base}/d/d2/?token={TOKEN}")
    other.wait_for_function("window.sketchpilot && window.sketchpilot.page.state !== null")
    other.click("#btn-takeoff")
    overview.click('article[data-drone="d1"] a:text("Fly")')
    overview.wait_for_url(f"{fleet.base}/d/d1/")
    pilot = overview
    pilot.wait_for_function("window.sketchpilot && window.sketchpilot.page.state !== null")
    pilot.click("#btn-takeoff")
    for name in ("d1", "d2"):
        fleet.wait(lambda n=name: _pose(fleet, n)["z_m"] > 0.6, 30, f"{name} airborne")
    pilot.wait_for_timeout(1000)
    d1_before, d2_before = _pose(fleet, "d1"), _pose(fleet, "d2")

    pad = pilot.locator("#pad-translate")
    box = pad.bounding_box()
    assert box is not None
    x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    # cmd_vel is one more pilot: while the page's pilot holds the lease, it is refused.
    turn = b"\x00\x01\x00\x00" + struct.pack("<6d", 0, 0, 0, 0, 0, 0.8)
    with _bus(fleet) as session:
        # On a machine loaded far beyond its cores, a refresh relayed later than the dead
        # man's 0.3 s ends the stroke (it stays dead, as it should): stroke again then.
        for _ in range(3):
            pilot.mouse.move(x0, y0)
            pilot.mouse.down()
            pilot.mouse.move(x0, y0 - 0.4 * box["height"], steps=8)
            pilot.wait_for_timeout(300)
            for _ in range(5):
                session.put("d1/cmd_vel", turn)
            states = []
            for _ in range(8):
                pilot.wait_for_timeout(200)
                states.append(fleet.state("d1"))
            pilot.mouse.up()
            if max(s["command"][1] for s in states) > 0.2:
                break
            pilot.wait_for_timeout(500)
    assert max(s["command"][1] for s in states) > 0.2, states[-1]
    assert all(s["command"][3] == 0.0 for s in states)
    assert states[-1]["bus_dropped"] >= 5 and states[-1]["pilot"] is not None
    assert _forward_m(d1_before, states[-1]["sim_pose"]) > 0.3
    d2_after = _pose(fleet, "d2")
    assert math.dist((d2_before["x_m"], d2_before["y_m"]), (d2_after["x_m"], d2_after["y_m"])) < 0.2
    assert fleet.state("d2")["command"] == [0.0, 0.0, 0.0, 0.0]
    other.context.close()
    pilot.context.close()


def test_bad_bus_input_is_dropped_counted_and_the_drone_keeps_hovering(fleet: Fleet) -> None:
    before = fleet.state("d2")["bus_dropped"]
    with _bus(fleet) as session:
        nan_twist = b"\x00\x01\x00\x00" + struct.pack("<6d", 0.5, 0, 0, 0, 0, math.nan)
        # Junk, a NaN, and a message far over a Twist's size (within one Zenoh batch, so
        # that the transport delivers it rather than dropping its fragments).
        for payload in (b"junk", nan_twist, bytes(20_000)):
            session.put("d2/cmd_vel", payload)
        session.put("d2/land", b"\x00\x01")
        fleet.wait(lambda: fleet.state("d2")["bus_dropped"] >= before + 4, 10, "drops counted")
    state = fleet.state("d2")
    assert state["drone_state"] in ("hovering", "flying")
    assert state["command"] == [0.0, 0.0, 0.0, 0.0]
    assert "dropped a message on d2/cmd_vel" in fleet.nodes["d2"].text()


def test_the_photos_on_a_nodes_disk_show_through_the_ground_station(fleet: Fleet) -> None:
    assert [c["name"] for c in fleet.get("/d/d1/api/collections")] == ["seeded"]
    collection = fleet.get("/d/d1/api/collections/seeded?limit=5")
    assert collection["images"] == 2
    image = collection["samples"][0]["image"]
    assert image.startswith("/d/d1/data/seeded/images/")
    request = Request(f"{fleet.base}{image}", headers={"Authorization": f"Bearer {TOKEN}"})
    with urlopen(request, timeout=10) as response:
        assert response.headers["Content-Type"] == "image/jpeg"
        assert response.read(2) == b"\xff\xd8"
    with pytest.raises(HTTPError) as missing:
        fleet.get("/d/d1/api/collections/nothing-here")
    assert missing.value.code == 404
    missing.value.close()


def test_a_dead_node_shows_link_lost_for_it_alone(fleet: Fleet, browser: Browser) -> None:
    overview = _open(browser, fleet.link)
    overview.wait_for_selector('article[data-drone="d2"]')
    # Stop all: both hover, automatic flight suspended.
    overview.click("#btn-stop-all")
    fleet.wait(lambda: all(fleet.state(n)["stopped"] for n in ("d1", "d2")), 10, "all stopped")
    cockpit = _open(browser, f"{fleet.base}/d/d2/?token={TOKEN}")
    cockpit.wait_for_function("window.sketchpilot && window.sketchpilot.page.state !== null")
    fleet.nodes["d2"].kill()
    cockpit.wait_for_selector("#messages >> text=d2 is not answering", timeout=10_000)
    cockpit.context.close()
    overview.wait_for_function(
        "() => document.querySelector('article[data-drone=\"d2\"] .link').textContent"
        " === 'link lost'",
        timeout=10_000,
    )
    assert _tile_link(overview, "d1") == "ok"
    overview.context.close()


def test_a_restarted_ground_station_finds_the_flying_drones_again(fleet: Fleet) -> None:
    assert fleet.state("d1")["drone_state"] in ("hovering", "flying")
    assert fleet.ground is not None
    fleet.ground.stop()
    fleet.start_ground()
    fleet.wait(lambda: fleet.links().get("d1") == "ok", 60, "d1 found again")
    # It hovered meanwhile (no ground station: every stroke stopped) and still flies.
    state = fleet.state("d1")
    assert state["drone_state"] in ("hovering", "flying") and state["stopped"]
    assert fleet.links().get("d2") is None  # a new ground station never saw the dead one
