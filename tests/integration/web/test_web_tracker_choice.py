"""`serve` (its default tracker) and `serve --tracker learned`: a target drawn on the
video is tracked by the learned tracker (NanoTrack v2 with a checking filter), and the
flight log says which flew."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from page_rig import next_message, serve_page, take_off
from sketchpilot.clock import WallClock
from sketchpilot.control import station
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.geometry import BoxPx
from sketchpilot.log.reader import read_flight_log
from sketchpilot.vision.factory import make_tracker
from sketchpilot.vision.learned import LearnedTracker
from sketchpilot.vision.tracker import Tracker


@pytest.mark.parametrize("kind", ["default", "learned"])
def test_serve_tracks_the_ball_with_the_learned_tracker_and_logs_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kind: str
) -> None:
    built: list[Tracker] = []

    def spied(kind: str, rng: np.random.Generator) -> Tracker:
        tracker = make_tracker(kind, rng)
        built.append(tracker)
        return tracker

    monkeypatch.setattr(station, "make_tracker", spied)

    async def scenario() -> tuple[list[dict[str, Any]], BoxPx, BoxPx]:
        clock = WallClock()
        sim = SimDrone(clock=clock, paced=True)
        async with serve_page(DroneHandle(sim), clock, tmp_path, tracker=kind) as page:
            await take_off(page.ws, sim)
            truth = sim.last_truth
            assert truth is not None
            ball = truth.object("ball")
            assert ball.visible and ball.box_px is not None, "the ball is not in view"
            await page.ws.send_json({"type": "target", "box_px": ball.box_px.as_list()})
            tracked = []
            while len(tracked) < 20:  # two seconds of the page's 10 Hz state
                state = await next_message(page.ws, lambda m: m["type"] == "state", 5)
                if state["track"] is not None:
                    tracked.append(state["track"])
            last = sim.last_truth
            assert last is not None and last.object("ball").box_px is not None
            return tracked, BoxPx(*tracked[-1]["box_px"]), last.object("ball").box_px

    tracked, box, truth_box = asyncio.run(asyncio.wait_for(scenario(), 120))
    assert all(t["ok"] for t in tracked[5:]), tracked
    assert box.iou(truth_box) > 0.5, (box, truth_box)
    logs = sorted((tmp_path / "logs").glob("*.mcap"))
    # (the log names the tracker that flew, not the name it was asked for by)
    assert logs and read_flight_log(logs[-1]).metadata["tracker"] == "learned"
    # The selection's tracker was the learned one, and its network was asked.
    assert built and all(isinstance(t, LearnedTracker) for t in built)
    assert any(t.asked > 0 for t in built if isinstance(t, LearnedTracker))
