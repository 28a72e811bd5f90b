"""Stop wins, strokes open only with a start, and selections that cannot be a target are
refused: the real server on loopback, real WebSockets, real `Flight` behind it. The judge
is the command the drone was sent at every 10 ms step and the pose it flew to."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stop_rig import FORWARD, OFF_CENTRE_BOX, StopRig, answered, receive, run, stroke

from sketchpilot.geometry import BoxPx


async def turns_towards_the_target_after(r: StopRig, ws: Any, action: str) -> None:
    """Press `action`: within 0.3 s the autopilot turns right, towards OFF_CENTRE_BOX."""
    await ws.send_json({"type": "button", "action": action})
    await answered(ws)
    pressed_s = r.clock.now_s()
    await r.fly(0.3)
    assert any(c.yaw_rate < 0 for c in r.flown_since(pressed_s))


# --- 1. after Stop, only Go or a take-off resumes automatic flight ---------------------


def test_a_selection_by_anyone_after_a_stop_flies_nothing_until_go() -> None:
    async def scenario(r: StopRig) -> None:
        a, b, c = await r.ws(), await r.ws(), await r.ws()
        await a.send_json({"type": "button", "action": "takeoff"})
        await a.send_json(stroke("translate", "start", FORWARD))
        await answered(a)
        await r.fly(0.05)
        assert r.drone.command.pitch > 0  # A holds a stroke
        await c.send_json({"type": "button", "action": "stop"})
        await answered(c)
        stop_s = r.clock.now_s()
        pose = r.drone.pose
        # B is not the pilot; it selects a target, and A's finger is still down.
        await b.send_json({"type": "target", "box_px": OFF_CENTRE_BOX})
        note = await receive(b, "event", lambda m: m["code"] == "selected_while_stopped")
        assert "press Go" in note["text"]
        for _ in range(10):
            await a.send_json(stroke("translate", "move", FORWARD))
            await r.fly(0.1)
        await answered(a)
        await r.fly(0.2)
        assert all(c.is_hover for c in r.flown_since(stop_s))
        assert r.drone.pose == pose
        state = r.hub.state()
        assert state.stopped and state.mode == "MANUAL"
        assert state.target_box_px == BoxPx(*OFF_CENTRE_BOX)  # remembered and shown
        assert any("press Go" in w for w in state.warnings)
        # Go (A's lease has run out: anyone may press it) resumes tracking the new target.
        await turns_towards_the_target_after(r, b, "go")
        assert r.hub.state().mode == "TRACKING"

    run(scenario)


def test_land_then_take_off_resumes_the_target_selected_on_the_ground() -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_json({"type": "button", "action": "land"})
        await ws.send_json({"type": "target", "box_px": OFF_CENTRE_BOX})
        await answered(ws)
        start_s = r.clock.now_s()
        await r.fly(0.5)
        assert all(c.is_hover for c in r.flown_since(start_s))
        await turns_towards_the_target_after(r, ws, "takeoff")

    run(scenario)


def test_the_selection_is_no_longer_drawn_once_the_flight_lets_the_target_go() -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_json({"type": "button", "action": "takeoff"})
        await ws.send_json({"type": "target", "box_px": OFF_CENTRE_BOX})
        await answered(ws)
        await r.fly(0.2)
        assert r.hub.state().target_box_px == BoxPx(*OFF_CENTRE_BOX)
        r.tracker.sure = False  # lost, and not found again before the timeout
        await r.fly(1.0)
        assert r.hub.state().mode == "LOST"
        assert r.hub.state().target_box_px == BoxPx(*OFF_CENTRE_BOX)  # still searched for
        await r.fly(3.0)
        state = r.hub.state()
        assert state.mode == "MANUAL" and state.track is None
        assert state.target_box_px is None

    run(scenario)


def test_a_collection_started_before_a_target_says_what_it_waits_for(tmp_path: Path) -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_json({"type": "collect", "action": "start", "label": "ball", "name": "b1"})
        note = await receive(ws, "event", lambda m: m["code"] == "collect_waits")
        assert note["text"] == (
            "Collecting 'b1': photos are kept while a target is tracked: draw a box around "
            "it on the video."
        )
        await ws.send_json({"type": "button", "action": "takeoff"})
        await ws.send_json({"type": "target", "box_px": OFF_CENTRE_BOX})
        await answered(ws)
        await r.fly(1.5)
        collection = r.hub.state().collection
        assert collection is not None and collection.images_kept >= 1
        # Stopped on the target: Go is what resumes the photos, not a new box.
        await ws.send_json({"type": "collect", "action": "stop"})
        await ws.send_json({"type": "button", "action": "stop"})
        await ws.send_json({"type": "collect", "action": "start", "label": "ball", "name": "b2"})
        note = await receive(ws, "event", lambda m: m["code"] == "collect_waits")
        assert "once tracking resumes: press Go" in note["text"]

    run(scenario, data_dir=tmp_path)


# --- 2. only `start` opens a stroke ----------------------------------------------------


def test_a_move_without_a_start_is_refused_and_flies_nothing() -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_json({"type": "button", "action": "takeoff"})
        start_s = r.clock.now_s()
        for _ in range(5):
            await ws.send_json(stroke("translate", "move", FORWARD))
            await r.fly(0.05)
        event = await receive(ws, "event", lambda m: m["code"] == "stroke_closed")
        assert event["level"] == "error" and "start a new stroke" in event["text"]
        await answered(ws)
        await r.fly(0.05)
        assert all(c.is_hover for c in r.flown_since(start_s))
        assert r.hub.state().pilot is None  # a refused move takes no lease

    run(scenario)


def test_a_frozen_page_stays_hovering_when_it_wakes_up_and_resends_its_stroke() -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_json({"type": "button", "action": "takeoff"})
        await ws.send_json(stroke("translate", "start", FORWARD))
        await answered(ws)
        await r.fly(0.1)
        assert r.drone.command.pitch > 0
        await r.fly(0.5)  # frozen (SIGSTOP): the dead man hovers the drone
        frozen_s = r.clock.now_s() - 0.2
        for _ in range(10):  # it continues (SIGCONT) and resends its held stroke
            await ws.send_json(stroke("translate", "move", FORWARD))
            await r.fly(0.05)
        await receive(ws, "event", lambda m: m["code"] == "stroke_closed")
        await answered(ws)
        await r.fly(0.05)
        assert all(c.is_hover for c in r.flown_since(frozen_s))
        # Lifting the finger and starting again flies.
        await ws.send_json(stroke("translate", "end"))
        await ws.send_json(stroke("translate", "start", FORWARD))
        await answered(ws)
        await r.fly(0.05)
        assert r.drone.command.pitch > 0

    run(scenario)


# --- 3. selections that cannot be a target; tracking on the ground; guard and floor ----


def test_selections_too_large_or_mostly_outside_the_image_are_refused() -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        for box, words in (
            ([0, 0, 1e6, 1e6], "mostly outside"),
            ([0, 0, 320, 180], "too large"),
            ([100, 10, 60, 150], "too large"),  # 83 % of the height
            ([300, 100, 100, 40], "mostly outside"),
        ):
            await ws.send_json({"type": "target", "box_px": box})
            event = await receive(ws, "event")
            assert event["level"] == "error" and words in event["text"], (box, event)
        await answered(ws)
        assert r.hub.state().target_box_px is None and r.hub.state().mode == "MANUAL"

    run(scenario)


def test_tracking_on_the_ground_commands_nothing_and_starts_with_the_take_off() -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_json({"type": "target", "box_px": OFF_CENTRE_BOX})
        await answered(ws)
        start_s = r.clock.now_s()
        await r.fly(1.0)
        assert r.hub.state().mode == "TRACKING"
        assert all(c.is_hover for c in r.flown_since(start_s))
        assert any("take-off" in w for w in r.hub.state().warnings)
        await turns_towards_the_target_after(r, ws, "takeoff")

    run(scenario)


def test_a_target_that_never_shrinks_is_backed_off_from_briefly_then_held() -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_json({"type": "button", "action": "takeoff"})
        await ws.send_json({"type": "target", "box_px": [140, 60, 40, 60]})
        await answered(ws)
        await r.fly(0.2)
        # The tracker now says the target fills 80 % of the height, however far we go.
        r.tracker.says = BoxPx(100, 18, 120, 144)
        x0_m = r.drone.pose.x_m
        start_s = r.clock.now_s()
        await r.fly(6.0)
        backed = [c for c in r.flown_since(start_s) if c.pitch < 0]
        assert backed  # the guard did back off ...
        assert len(backed) * 0.01 <= 2.1  # ... for at most 2 s
        assert x0_m - r.drone.pose.x_m < 0.35
        assert all(c.pitch == 0 for c in r.flown_since(start_s + 2.2))
        assert any("holding position" in w for w in r.hub.state().warnings)

    run(scenario)


def test_the_altitude_floor_holds_whatever_the_tracker_says() -> None:
    async def scenario(r: StopRig) -> None:
        ws = await r.ws()
        await ws.send_json({"type": "button", "action": "takeoff"})
        await ws.send_json({"type": "target", "box_px": [140, 60, 40, 40]})
        await answered(ws)
        await r.fly(0.2)
        r.tracker.says = BoxPx(140, 139, 40, 40)  # always at the bottom of the image
        lowest_m = r.drone.pose.z_m
        for _ in range(40):
            await r.fly(0.1)
            lowest_m = min(lowest_m, r.drone.pose.z_m)
        assert 0.25 <= lowest_m < 0.5  # it did descend, down to the floor and no further

    run(scenario)
