"""The web server through aiohttp's test client on loopback: every route and message."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Callable, Coroutine
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from aiohttp import WSMsgType, web
from aiohttp.test_utils import TestClient, TestServer
from stop_rig import receive

from sketchpilot.clock import FakeClock
from sketchpilot.command import ALL_AXES, Axis, Command, PartialCommand
from sketchpilot.control.autopilot import OrbitPlan
from sketchpilot.control.loop import Assist, AssistExtras, AssistStatus, ControlLoop
from sketchpilot.drone.api import DroneState
from sketchpilot.errors import CollectionError, CommandRejected
from sketchpilot.events import Event, EventBus, UserAction
from sketchpilot.geometry import BoxPx
from sketchpilot.web.app import compose
from sketchpilot.web.auth import COOKIE_NAME, Auth
from sketchpilot.web.hub import Hub
from sketchpilot.web.session import HubParams
from sketchpilot.web.video import BOUNDARY
from web_fakes import FakeDrone, bare_station

TOKEN = "test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


@dataclass
class Rig:
    client: TestClient[web.Request, web.Application]
    clock: FakeClock
    drone: FakeDrone
    hub: Hub
    loop: ControlLoop

    async def ws(self, origin: str | None = None) -> Any:
        headers = dict(AUTH)
        if origin is not None:
            headers["Origin"] = origin
        return await self.client.ws_connect("/ws", headers=headers)

    async def greeted(self, count: int) -> list[Any]:
        """`count` connected WebSockets, each past its hello message."""
        sockets = [await self.ws() for _ in range(count)]
        for ws in sockets:
            await hello(ws)
        return sockets

    async def tick(self, seconds: float = 0.01) -> None:
        """Advance the simulated clock in 10 ms steps, letting the loop run each tick."""
        for _ in range(max(1, round(seconds / 0.01))):
            self.clock.advance(0.01)
            for _ in range(3):
                await asyncio.sleep(0)


@contextlib.asynccontextmanager
async def rig(
    params: HubParams | None = None,
    extras: AssistExtras | None = None,
    assist: Assist | None = None,
    journal: Callable[[Event], None] | None = None,
) -> AsyncIterator[Rig]:
    clock = FakeClock(100.0)
    drone = FakeDrone(clock)
    await drone.connect()
    bus = EventBus()
    if journal is not None:
        bus.subscribe(journal)
    station = compose(
        bare_station(drone, clock, assist=assist, extras=extras, bus=bus),
        Auth(TOKEN),
        params=params,
    )
    app = station.app
    client = TestClient(TestServer(app, host="127.0.0.1", port=0))
    await client.start_server()
    try:
        yield Rig(client, clock, drone, station.hub, station.loop)
    finally:
        await client.close()
        await drone.close()


def run(
    scenario: Callable[[Rig], Coroutine[Any, Any, None]],
    params: HubParams | None = None,
    extras: AssistExtras | None = None,
    assist: Assist | None = None,
    journal: Callable[[Event], None] | None = None,
) -> None:
    async def main() -> None:
        async with rig(params, extras, assist, journal) as r:
            await asyncio.wait_for(scenario(r), timeout=20)

    asyncio.run(main())


async def hello(ws: Any) -> dict[str, Any]:
    return await receive(ws, "hello")


async def still_works(ws: Any) -> None:
    await ws.send_json({"type": "ping", "t_ms": 42.5})
    assert (await receive(ws, "pong"))["t_ms"] == 42.5


# --- access ---------------------------------------------------------------------------


def test_every_route_but_healthz_answers_401_without_the_token() -> None:
    async def scenario(r: Rig) -> None:
        for path in ("/", "/api/state", "/video.mjpg", "/ws", "/static/js/main.js"):
            response = await r.client.get(path)
            assert response.status == 401, path
            assert "token" in await response.text()
        wrong = await r.client.get("/api/state", headers={"Authorization": "Bearer nope-nope-nope"})
        assert wrong.status == 401
        health = await r.client.get("/healthz")
        assert health.status == 200 and (await health.text()).strip() == "ok"

    run(scenario)


def test_token_in_the_link_sets_a_cookie_that_opens_everything_else() -> None:
    async def scenario(r: Rig) -> None:
        page = await r.client.get(f"/?token={TOKEN}")
        assert page.status == 200
        assert 'id="pad-translate"' in await page.text()
        cookie = page.cookies[COOKIE_NAME]
        assert cookie.value == TOKEN and cookie["httponly"] and cookie["samesite"] == "Strict"
        # The test client's cookie jar now carries it.
        script = await r.client.get("/static/js/sketch.js")
        assert script.status == 200 and "strokeCommand" in await script.text()
        state = await r.client.get("/api/state")
        assert state.status == 200

    run(scenario)


def test_websocket_from_another_origin_is_refused_and_from_ours_accepted() -> None:
    async def scenario(r: Rig) -> None:
        response = await r.client.get(
            "/ws",
            headers={
                **AUTH,
                "Origin": "http://evil.example",
                "Connection": "Upgrade",
                "Upgrade": "websocket",
                "Sec-WebSocket-Version": "13",
                "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
            },
        )
        assert response.status == 403
        own = f"http://{r.client.host}:{r.client.port}"
        ws = await r.ws(origin=own)
        assert (await hello(ws))["you"]["name"].startswith("Guest")
        await ws.close()

    run(scenario)


# --- state ----------------------------------------------------------------------------


def test_api_state_has_the_fields_scripts_rely_on() -> None:
    async def scenario(r: Rig) -> None:
        state = await (await r.client.get("/api/state", headers=AUTH)).json()
        for key in (
            "drone_state",
            "mode",
            "battery_pct",
            "altitude_m",
            "pilot",
            "client_count",
            "track",
        ):
            assert key in state, key
        assert state["drone_state"] == "landed" and state["mode"] == "MANUAL"
        assert state["track"] is None and state["pilot"] is None and state["client_count"] == 0
        assert state["sim_pose"] == {"x_m": 0.0, "y_m": 0.0, "z_m": 0.0, "yaw_rad": 0.0}

    run(scenario)


def test_connecting_sends_hello_then_state_and_state_repeats_at_10_hz() -> None:
    async def scenario(r: Rig) -> None:
        ws = await r.ws()
        first = await hello(ws)
        assert first["camera_width_px"] == 320 and first["dead_man_ms"] == 300.0
        state = await receive(ws, "state")
        assert state["client_count"] == 1 and "clients" not in state
        # 10 Hz on the server's clock: advancing it 0.1 s brings a fresh state.
        await r.tick(0.1)
        later = await receive(ws, "state", lambda m: m["time_s"] >= state["time_s"] + 0.1 - 1e-9)
        assert later["drone_state"] == "landed"

    run(scenario)


# --- messages -------------------------------------------------------------------------


def test_takeoff_and_a_forward_stroke_fly_the_drone_forward() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "button", "action": "takeoff"})
        await receive(ws, "state", lambda m: m["drone_state"] == "flying")
        stroke = {"type": "stroke", "pad": "translate", "points": [[0.5, 0.5], [0.5, 0.1]]}
        await ws.send_json({**stroke, "phase": "start"})
        state = await receive(ws, "state", lambda m: m["pilot"] is not None)
        # default speed limit 0.5 caps the 0.4-long stroke at 0.4
        await r.tick(0.02)
        assert r.drone.command == Command(pitch=0.4)
        assert state["pilot"]["name"].startswith("Guest") and state["client_count"] == 1
        await ws.send_json({"type": "stroke", "pad": "translate", "phase": "end", "points": []})
        await still_works(ws)
        await r.tick(0.02)
        assert r.drone.command.is_hover

    run(scenario)


def test_target_selection_by_box_or_circle_is_shared_with_everyone() -> None:
    async def scenario(r: Rig) -> None:
        a, b = await r.greeted(2)
        await a.send_json({"type": "target", "box_px": [10, 20, 50, 40]})
        seen = await receive(b, "state", lambda m: m["target_box_px"] is not None)
        assert seen["target_box_px"] == [10.0, 20.0, 50.0, 40.0]
        circle = [[100, 50], [150, 60], [160, 100], [120, 120], [95, 90]]
        await b.send_json({"type": "target", "points_px": circle})
        newest = await receive(
            a, "state", lambda m: m["target_box_px"] not in (None, [10.0, 20.0, 50.0, 40.0])
        )
        assert newest["target_box_px"] == [95.0, 50.0, 65.0, 70.0]
        # Outside the 320 x 180 image: refused, nothing changes.
        await a.send_json({"type": "target", "box_px": [400, 300, 20, 20]})
        error = await receive(a, "event")
        assert error["level"] == "error" and "320 x 180" in error["text"]
        assert r.hub.target_box_px is not None and r.hub.target_box_px.x == 95.0

    run(scenario)


def test_speed_limit_setting_applies_to_strokes_and_names_can_be_set() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "settings", "speed_limit": 0.2, "name": "Ada"})
        await receive(ws, "state", lambda m: m["speed_limit"] == 0.2)
        await ws.send_json(
            {"type": "stroke", "pad": "yaw", "phase": "start", "points": [[0.5, 0.5], [0.9, 0.5]]}
        )
        state = await receive(ws, "state", lambda m: m["pilot"] is not None)
        assert state["pilot"]["name"] == "Ada"
        await still_works(ws)
        await r.tick(0.02)
        assert r.drone.command == Command(yaw_rate=-0.2)

    run(scenario)


BAD_MESSAGES: list[tuple[str, str]] = [
    ("not JSON", "{"),
    ("not an object", "[1, 2]"),
    ("unknown type", json.dumps({"type": "fly_to_the_moon"})),
    ("missing field", json.dumps({"type": "stroke", "pad": "translate", "phase": "start"})),
    ("unknown field", json.dumps({"type": "button", "action": "land", "extra": 1})),
    (
        "unknown pad",
        json.dumps({"type": "stroke", "pad": "roll", "phase": "start", "points": [[0, 0]]}),
    ),
    ("unknown button", json.dumps({"type": "button", "action": "selfdestruct"})),
    (
        "out of range point",
        json.dumps({"type": "stroke", "pad": "yaw", "phase": "move", "points": [[0, 0], [1e9, 0]]}),
    ),
    ("wrong type", json.dumps({"type": "settings", "speed_limit": "fast"})),
    ("speed limit above 1", json.dumps({"type": "settings", "speed_limit": 2})),
    ("box with no area", json.dumps({"type": "target", "box_px": [1, 2, 0, 5]})),
    (
        "both box and points",
        json.dumps({"type": "target", "box_px": [1, 2, 3, 4], "points_px": [[1, 2]] * 3}),
    ),
    (
        "too many points",
        json.dumps({"type": "stroke", "pad": "yaw", "phase": "move", "points": [[0.5, 0.5]] * 300}),
    ),
    ("oversized", json.dumps({"type": "ping", "t_ms": 1, "pad": "x" * 70_000})),
    ("NaN", '{"type": "ping", "t_ms": NaN}'),
]


def test_every_kind_of_bad_message_gets_an_error_event_and_changes_nothing() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        before = r.hub.state().to_json()
        for name, text in BAD_MESSAGES:
            await ws.send_str(text)
            event = await receive(ws, "event")
            assert event["level"] == "error" and event["code"] == "invalid_message", name
            assert event["text"], name
        await ws.send_bytes(b"\xff\xfe")
        assert (await receive(ws, "event"))["code"] == "invalid_message"
        await still_works(ws)
        after = r.hub.state().to_json()
        for key in ("drone_state", "speed_limit", "target_box_px", "pilot", "command"):
            assert after[key] == before[key], key
        assert r.drone.calls == ["connect"]

    run(scenario)


def test_rejected_drone_requests_come_back_as_events() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "button", "action": "reset"})
        event = await receive(ws, "event")
        assert event["code"] == "rejected" and "crashed" in event["text"]
        await still_works(ws)

    run(scenario)


# --- several browsers -----------------------------------------------------------------


def test_second_browser_is_refused_the_pads_but_its_stop_wins() -> None:
    async def scenario(r: Rig) -> None:
        a, b = await r.greeted(2)
        await a.send_json({"type": "button", "action": "takeoff"})
        await a.send_json({"type": "settings", "name": "Ada"})
        await receive(b, "state", lambda m: m["drone_state"] == "flying")
        held = {"type": "stroke", "pad": "translate", "points": [[0.5, 0.5], [0.75, 0.5]]}
        await a.send_json({**held, "phase": "start"})
        await receive(b, "state", lambda m: m["pilot"] is not None and m["pilot"]["name"] == "Ada")
        await b.send_json({**held, "phase": "start"})
        busy = await receive(b, "event")
        assert busy["code"] == "pilot_busy" and "Ada is piloting" in busy["text"]
        # Takeoff and go are the pilot's too; speeding up is refused, slowing down is not.
        await b.send_json({"type": "button", "action": "go"})
        assert (await receive(b, "event"))["code"] == "pilot_busy"
        await r.tick(0.02)
        assert r.drone.command == Command(roll=-0.25)
        await b.send_json({"type": "button", "action": "stop"})
        stopped = await receive(a, "state", lambda m: m["stopped"])
        assert stopped["command"] == [0.0, 0.0, 0.0, 0.0]
        assert r.drone.command.is_hover
        # A's finger is still down: its refreshes do not fly until a new stroke starts.
        await a.send_json({**held, "phase": "move"})
        await still_works(a)
        await r.tick(0.02)
        assert r.drone.command.is_hover

    run(scenario)


def test_pilot_lease_passes_one_second_after_the_last_stroke() -> None:
    async def scenario(r: Rig) -> None:
        a, b = await r.greeted(2)
        stroke = {"type": "stroke", "pad": "yaw", "points": [[0.5, 0.5], [0.2, 0.5]]}
        await a.send_json({**stroke, "phase": "start"})
        await a.send_json({**stroke, "phase": "end", "points": []})
        await still_works(a)
        await r.tick(0.9)
        await b.send_json({**stroke, "phase": "start"})
        assert (await receive(b, "event"))["code"] == "pilot_busy"
        await r.tick(0.2)
        await b.send_json({**stroke, "phase": "start"})
        state = await receive(a, "state", lambda m: m["pilot"] is not None)
        assert state["pilot"]["name"].startswith("Guest") and state["client_count"] == 2
        assert (await receive(b, "state", lambda m: m["pilot"] is not None))["pilot"] == state[
            "pilot"
        ]

    run(scenario)


def test_dead_man_hovers_the_drone_300_ms_after_the_last_refresh() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "button", "action": "takeoff"})
        stroke = {"type": "stroke", "pad": "altitude", "points": [[0.5, 0.5], [0.5, 0.2]]}
        await ws.send_json({**stroke, "phase": "start"})
        await still_works(ws)
        await r.tick(0.25)
        assert r.drone.command == Command(vz=0.3)
        # The page stops refreshing (a frozen phone): at 300 ms the drone hovers.
        await r.tick(0.08)
        assert r.drone.command.is_hover

    run(scenario)


def test_a_closed_tab_ends_its_strokes_at_once() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json(
            {"type": "stroke", "pad": "yaw", "phase": "start", "points": [[0.5, 0.5], [0.1, 0.5]]}
        )
        await still_works(ws)
        await r.tick(0.02)
        assert r.drone.command == Command(yaw_rate=0.4)
        await ws.close()
        for _ in range(50):
            await asyncio.sleep(0.01)
            if not r.hub.sessions:
                break
        await r.tick(0.02)
        assert r.drone.command.is_hover and r.hub.state().pilot is None

    run(scenario)


def test_a_flooding_client_is_rate_limited_but_emergency_still_gets_through() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "button", "action": "takeoff"})
        for k in range(120):
            await ws.send_json({"type": "ping", "t_ms": k})
        await ws.send_json({"type": "button", "action": "emergency"})
        warning = await receive(ws, "event", lambda m: m["code"] == "rate_limited")
        assert warning["level"] == "warning"
        await receive(ws, "state", lambda m: m["drone_state"] == "emergency")
        assert "emergency" in r.drone.calls

    run(scenario, HubParams(rate_per_s=10.0, burst=50.0))


def test_land_from_any_browser_lands_the_drone() -> None:
    async def scenario(r: Rig) -> None:
        a, b = await r.greeted(2)
        await a.send_json({"type": "button", "action": "takeoff"})
        await a.send_json(
            {"type": "stroke", "pad": "yaw", "phase": "start", "points": [[0.5, 0.5], [0.1, 0.5]]}
        )
        await receive(b, "state", lambda m: m["pilot"] is not None)
        await b.send_json({"type": "button", "action": "land"})
        await receive(a, "state", lambda m: m["drone_state"] == "landed")
        assert r.drone.state is DroneState.LANDED

    run(scenario)


# --- video ----------------------------------------------------------------------------


def test_mjpeg_stream_sends_each_jpeg_followed_by_the_next_parts_headers() -> None:
    async def scenario(r: Rig) -> None:
        response = await r.client.get("/video.mjpg", headers=AUTH)
        assert response.status == 200
        assert response.headers["Content-Type"] == f"multipart/x-mixed-replace; boundary={BOUNDARY}"
        headers = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n\r\n".encode()
        buffer = b""
        for _ in range(3):
            while r.hub.state().video_viewers == 0:
                await asyncio.sleep(0.01)
            r.drone.step(0.033)
            # Read until the headers of the part after this JPEG have arrived.
            while buffer.count(headers) < 2:
                buffer += await asyncio.wait_for(response.content.read(65536), timeout=5)
            start = buffer.index(headers) + len(headers)
            end = buffer.index(b"\r\n" + headers, start)
            image = cv2.imdecode(np.frombuffer(buffer[start:end], np.uint8), cv2.IMREAD_COLOR)
            assert image is not None and image.shape == (180, 320, 3)
            assert abs(int(image[90, 160, 1]) - r.drone.last_truth.frame_id % 256) <= 3  # type: ignore[union-attr]
            buffer = buffer[end + 2 :]
        response.close()

    run(scenario)


class RecordingExtras:
    """Orbit and collection as the hub sees them, recording what it is asked."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []

    def start_orbit(self, plan: OrbitPlan, now_s: float) -> None:
        self.calls.append(("start_orbit", plan.direction.value, plan.speed_deg_s))

    def stop_orbit(self, now_s: float) -> None:
        self.calls.append(("stop_orbit",))

    def start_collection(self, name: str, label: str) -> None:
        if label == "taken":
            raise CollectionError("already collecting 'x': stop it first")
        self.calls.append(("start_collection", name, label))

    def stop_collection(self) -> None:
        self.calls.append(("stop_collection",))


def test_orbit_and_collect_need_tracking_on_the_server() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "orbit", "action": "start"})
        event = await receive(ws, "event")
        assert event["code"] == "rejected" and "not available" in event["text"]
        await ws.send_json({"type": "collect", "action": "start", "label": "ball"})
        assert (await receive(ws, "event"))["code"] == "rejected"

    run(scenario)


def test_orbit_and_collect_requests_reach_the_assist() -> None:
    extras = RecordingExtras()

    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "orbit", "action": "start"})
        refused = await receive(ws, "event")  # an orbit flies round the target: in the air
        assert refused["code"] == "rejected" and "take off, then start" in refused["text"]
        await ws.send_json({"type": "button", "action": "takeoff"})
        await receive(ws, "state", lambda m: m["drone_state"] == "flying")
        await ws.send_json({"type": "orbit", "action": "start", "direction": "left"})
        await ws.send_json({"type": "orbit", "action": "stop"})
        await ws.send_json({"type": "collect", "action": "start", "label": "Soccer Ball!"})
        await ws.send_json({"type": "collect", "action": "start", "label": "taken"})
        assert "already collecting" in (await receive(ws, "event"))["text"]
        await ws.send_json({"type": "collect", "action": "stop"})
        await still_works(ws)

    run(scenario, extras=extras)
    assert extras.calls[:2] == [("start_orbit", "left", 8.0), ("stop_orbit",)]
    kind, name, label = extras.calls[2]
    assert kind == "start_collection" and label == "Soccer Ball!"
    assert name.startswith("soccer-ball-") and len(name) == len("soccer-ball-20260101-120000")
    assert extras.calls[3] == ("stop_collection",)


class PickyAssist:
    """An assist that refuses selections smaller than 50 px and reports TRACKING."""

    def __init__(self) -> None:
        self.selected: list[BoxPx] = []

    def autopilot_command(self, now_s: float) -> PartialCommand | None:
        return None

    def pilot_axes(self) -> frozenset[Axis]:
        return ALL_AXES

    @property
    def steering(self) -> bool:
        return bool(self.selected)

    def select_target(self, box_px: BoxPx, image_size_px: tuple[int, int], now_s: float) -> None:
        if box_px.w < 50:
            raise CommandRejected("the selection box is too small: draw at least 50 px")
        self.selected.append(box_px)

    def stop(self, now_s: float) -> None:
        pass

    def go(self, now_s: float) -> None:
        pass

    def status(self) -> AssistStatus:
        return AssistStatus(mode="TRACKING" if self.selected else "MANUAL")


def test_a_selection_the_assist_refuses_changes_nothing_and_says_why() -> None:
    assist = PickyAssist()

    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "target", "box_px": [10, 10, 60, 60]})
        await receive(ws, "state", lambda m: m["mode"] == "TRACKING")
        await ws.send_json({"type": "target", "box_px": [100, 10, 20, 20]})
        event = await receive(ws, "event")
        assert event["code"] == "rejected" and "too small" in event["text"]
        assert r.hub.state().target_box_px == BoxPx(10, 10, 60, 60)

    run(scenario, assist=assist)
    assert assist.selected == [BoxPx(10, 10, 60, 60)]


def test_the_bus_hears_who_pilots_what_was_selected_and_stop_and_go() -> None:
    heard: list[tuple[str, str]] = []

    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "settings", "name": "Ada"})
        await ws.send_json(
            {"type": "stroke", "pad": "yaw", "phase": "start", "points": [[0.5, 0.5], [0.2, 0.5]]}
        )
        await ws.send_json({"type": "target", "box_px": [10, 10, 60, 60]})
        await ws.send_json({"type": "button", "action": "stop"})
        await ws.send_json({"type": "button", "action": "go"})
        await still_works(ws)
        await r.tick(1.2)
        await receive(ws, "state", lambda m: m["pilot"] is None)

    def hear(event: Event) -> None:
        if isinstance(event, UserAction):
            heard.append((event.code.value, event.text))

    run(scenario, journal=hear)
    codes = [code for code, _ in heard]
    assert codes == ["pilot", "select", "stop", "go", "pilot"]
    assert heard[0][1] == "Ada" and heard[-1][1] == ""
    assert "[10, 10, 60, 60] px" in heard[1][1]


class BrokenAssist(PickyAssist):
    def go(self, now_s: float) -> None:
        raise RuntimeError("a bug in the assist")


def test_a_failure_below_the_hub_is_reported_and_the_connection_survives() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "button", "action": "go"})
        event = await receive(ws, "event")
        assert event["code"] == "internal_error" and "button" in event["text"]
        await still_works(ws)

    run(scenario, assist=BrokenAssist())


def test_a_selection_waits_for_go_and_a_take_off_ends_a_stop() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "button", "action": "stop"})
        await receive(ws, "state", lambda m: m["stopped"])
        await ws.send_json({"type": "target", "box_px": [10, 10, 60, 60]})
        event = await receive(ws, "event", lambda m: m["code"] == "selected_while_stopped")
        assert "press Go" in event["text"]
        shown = await receive(ws, "state", lambda m: m["target_box_px"] is not None)
        assert shown["stopped"]
        await ws.send_json({"type": "button", "action": "go"})
        await receive(ws, "state", lambda m: not m["stopped"])
        await ws.send_json({"type": "button", "action": "land"})
        await receive(ws, "state", lambda m: m["stopped"])
        await ws.send_json({"type": "button", "action": "takeoff"})
        await receive(ws, "state", lambda m: not m["stopped"] and m["drone_state"] == "flying")

    run(scenario, assist=PickyAssist())


def test_a_client_that_keeps_flooding_is_disconnected_and_others_fly_on() -> None:
    async def scenario(r: Rig) -> None:
        flooder, other = await r.greeted(2)
        for k in range(400):
            await flooder.send_json({"type": "ping", "t_ms": k})
        while True:
            msg = await asyncio.wait_for(flooder.receive(), timeout=5)
            if msg.type in (WSMsgType.CLOSE, WSMsgType.CLOSED, WSMsgType.CLOSING):
                break
        assert flooder.close_code == 1008
        await still_works(other)
        assert len(r.hub.sessions) == 1

    run(scenario, HubParams(rate_per_s=10.0, burst=50.0, flood_drops=100))


def test_crashes_emergencies_and_a_low_battery_are_announced() -> None:
    async def scenario(r: Rig) -> None:
        (ws,) = await r.greeted(1)
        await ws.send_json({"type": "button", "action": "emergency"})
        event = await receive(
            ws, "event", lambda m: m["code"] == "emergency" and m["level"] == "error"
        )
        assert "Reset" in event["text"]
        r.drone.battery_pct = 12.0
        r.drone.publish()
        low = await receive(ws, "event", lambda m: m["code"] == "low_battery")
        assert low["level"] == "warning" and "12%" in low["text"]

    run(scenario)
