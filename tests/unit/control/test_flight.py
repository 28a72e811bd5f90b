"""Flight: the real tracker on synthetic frames, the real collector, a fake clock."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import math
import resource
import signal
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import numpy as np
import pytest

from sketchpilot.clock import FakeClock
from sketchpilot.command import Command
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.autopilot import AutopilotParams, OrbitPlan
from sketchpilot.control.flight import Flight
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.modes import Mode, ModeRefused
from sketchpilot.control.orbit import OrbitParams, OrbitPhase
from sketchpilot.control.station import Station
from sketchpilot.dataset.collector import CollectorParams, DatasetCollector
from sketchpilot.drone.api import DroneState, Frame, Telemetry
from sketchpilot.errors import CollectionError, CommandRejected
from sketchpilot.events import Event, EventBus, FlightNotice, NoticeCode, Tracked
from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.sim.truth import GroundTruth, ObjectTruth
from sketchpilot.vision.factory import make_tracker
from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene
from sketchpilot.vision.tracker import Tracker, TrackResult

FPS = 30.0
# A small camera keeps the synthetic frames cheap to draw; the flight is size-agnostic.
SIZE = (320, 180)


class Camera:
    """Synthetic frames on the fake clock: one call, one frame, 1/30 s later."""

    def __init__(self, clock: FakeClock, occluded: tuple[int, int] | None = None) -> None:
        params = SyntheticParams(
            n_frames=400,
            scale_end=1.0,
            width_px=SIZE[0],
            height_px=SIZE[1],
            path_px=(4.0, 2.0),
            pan_px_per_frame=0.0,
            occluded_frames=occluded,
            radius_px=20.0,
        )
        self.scene = SyntheticScene(params, np.random.default_rng(3))
        self.clock = clock
        self.index = 0

    def next(self) -> Frame:
        frame = Frame(self.index, self.clock.now_s(), self.scene.frame(self.index))
        self.index += 1
        self.clock.advance(1 / FPS)
        return frame


def notices(events: list[Event]) -> list[FlightNotice]:
    return [e for e in events if isinstance(e, FlightNotice)]


def flight(clock: FakeClock, **kwargs: object) -> Flight:
    return Flight(lambda: make_tracker("default", np.random.default_rng(1)), clock, **kwargs)  # type: ignore[arg-type]


def feed(f: Flight, camera: Camera, n: int) -> None:
    async def go() -> None:
        for _ in range(n):
            await f.on_frame(camera.next())
            await f.flush()  # a real camera's next frame comes 33 ms later

    asyncio.run(go())


def start(f: Flight, camera: Camera) -> None:
    feed(f, camera, 1)
    f.select_target(camera.scene.box(camera.index - 1), SIZE, camera.clock.now_s())


def test_the_ground_truth_on_a_frame_names_the_selected_object_and_a_real_frame_none() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    box = camera.scene.box(0)
    ball = ObjectTruth("ball", "ball", box, True, (2.0, 0.0, 1.0), 2.0, 0.0)
    far = ObjectTruth("box", "box", BoxPx(250, 10, 30, 30), True, (2.0, 1.0, 1.0), 2.2, 0.4)
    image = camera.scene.frame(0)
    truth = GroundTruth(0, 0.0, Pose(0.0, 0.0, 1.0, 0.0), (far, ball))
    names = []
    for frame in (Frame(0, 0.0, image, truth), Frame(0, 0.0, image)):
        f = flight(clock)
        asyncio.run(f.on_frame(frame))
        f.select_target(box, SIZE, clock.now_s())
        names.append(f.target_name)
    assert names == ["ball", None]


def test_selecting_a_target_enters_tracking_and_the_autopilot_takes_yaw_and_altitude() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    f = flight(clock)
    assert f.autopilot_command(clock.now_s()) is None
    start(f, camera)
    feed(f, camera, 10)
    assert f.mode is Mode.TRACKING
    command = f.autopilot_command(clock.now_s())
    assert command is not None
    assert command.yaw_rate is not None and command.vz is not None
    assert command.roll is None and command.pitch is None
    assert f.pilot_axes() == frozenset({"roll", "pitch"})
    status = f.status()
    assert status.mode == "TRACKING" and status.track is not None and status.track.ok


def test_a_selection_before_any_frame_is_refused() -> None:
    with pytest.raises(CommandRejected, match="no camera image"):
        flight(FakeClock()).select_target(BoxPx(10, 10, 40, 40), SIZE, 0.0)


@pytest.mark.parametrize(
    ("box", "size", "message"),
    [
        (BoxPx(300, 10, 40, 40), SIZE, "not inside"),
        (BoxPx(-5, 10, 40, 40), SIZE, "not inside"),
        (BoxPx(10, 10, 3, 40), SIZE, "too small"),
        (BoxPx(10, 10, 40, 40), (1280, 720), "1280 x 720"),
    ],
)
def test_a_bad_selection_is_refused_with_a_message(
    box: BoxPx, size: tuple[int, int], message: str
) -> None:
    clock = FakeClock()
    f = flight(clock)
    feed(f, Camera(clock), 1)
    with pytest.raises(CommandRejected, match=message):
        f.select_target(box, size, clock.now_s())
    assert f.mode is Mode.MANUAL


def test_stop_leaves_tracking_at_once_and_go_resumes_it() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    f = flight(clock)
    start(f, camera)
    feed(f, camera, 3)
    f.stop(clock.now_s())
    assert f.mode is Mode.MANUAL
    assert f.autopilot_command(clock.now_s()) is None
    feed(f, camera, 3)
    f.go(clock.now_s())
    feed(f, camera, 2)
    assert f.mode is Mode.TRACKING
    assert f.autopilot_command(clock.now_s()) is not None


def test_a_decision_that_is_not_refreshed_expires_to_hover() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    f = flight(clock, params=FlightParams(command_timeout_s=0.2))
    start(f, camera)
    feed(f, camera, 5)
    clock.advance(0.25)
    command = f.autopilot_command(clock.now_s())
    assert command is not None and command.as_tuple() == (0.0, 0.0, 0.0, 0.0)


def test_an_orbit_needs_a_tracked_target_and_owns_every_axis() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    f = flight(clock)
    feed(f, camera, 1)
    with pytest.raises(ModeRefused, match="draw a box"):
        f.start_orbit(OrbitPlan(), clock.now_s())
    f.select_target(camera.scene.box(0), SIZE, clock.now_s())
    f.start_orbit(OrbitPlan(speed_deg_s=10), clock.now_s())
    feed(f, camera, 3)
    assert f.mode is Mode.ORBIT
    assert f.pilot_axes() == frozenset()
    command = f.autopilot_command(clock.now_s())
    assert command is not None and None not in command.as_tuple()
    f.stop_orbit(clock.now_s())
    assert f.mode is Mode.TRACKING and f.autopilot.orbit is None


def collecting_until_hidden(
    tmp_path: Path, tracker: Callable[[], Tracker] | None = None
) -> tuple[FakeClock, Camera, Flight, DatasetCollector, list[Event]]:
    """A flight collecting photos of the synthetic target, which hides from frame 40 on,
    with the default tracker (or `tracker`); its events are kept."""
    clock = FakeClock()
    camera = Camera(clock, occluded=(40, 400))
    events: list[Event] = []
    collector = DatasetCollector(tmp_path, CollectorParams(rate_hz=10.0, psr_threshold=5.0))
    make = tracker or (lambda: make_tracker("default", np.random.default_rng(1)))
    params = FlightParams(lost_timeout_s=1.0)
    f = Flight(make, clock, params=params, collector=collector, publish=events.append)
    start(f, camera)
    f.start_collection("ball", "soccer ball")
    return clock, camera, f, collector, events


def test_a_hidden_target_is_lost_collection_pauses_and_it_falls_back_to_manual(
    tmp_path: Path,
) -> None:
    clock, camera, f, collector, events = collecting_until_hidden(tmp_path)
    feed(f, camera, 39)
    kept_before = collector.status().count
    assert kept_before >= 5
    feed(f, camera, 10)
    assert f.mode is Mode.LOST
    command = f.autopilot_command(clock.now_s())
    assert command is not None and command.as_tuple() == (0.0, 0.0, 0.0, 0.0)
    assert f.pilot_axes() == frozenset({"roll", "pitch", "vz", "yaw_rate"})
    warnings = " ".join(f.status().warnings)
    assert "Target lost" in warnings and "Collection paused" in warnings
    assert any(e.code is NoticeCode.MODE and "lost" in e.text for e in notices(events))
    feed(f, camera, 25)
    assert collector.status().count == kept_before
    assert f.mode is Mode.MANUAL
    assert "back to manual" in " ".join(f.status().warnings)
    start(f, camera)  # selected again: the old target's "not found" goes at once
    assert f.mode is Mode.TRACKING
    assert "back to manual" not in " ".join(f.status().warnings)
    f.stop_collection()
    lines = (tmp_path / "ball" / "samples.jsonl").read_text().splitlines()
    assert len(lines) == kept_before
    assert json.loads((tmp_path / "ball" / "annotations.json").read_text())["images"]


def test_a_held_target_is_followed_and_no_photo_of_it_is_kept(tmp_path: Path) -> None:
    # The learned tracker asking for a look nothing reaches: each frame with the target
    # in view passes every other check, so it is held and never ok (and held for as
    # long as it takes here).
    clock, camera, f, collector, events = collecting_until_hidden(
        tmp_path,
        lambda: LearnedTracker(
            LearnedParams(ok_similarity=1.0, held_frames=100), np.random.default_rng(1)
        ),
    )
    feed(f, camera, 39)
    results = [e.result for e in events if isinstance(e, Tracked)]
    assert len(results) == 39 and not any(r.ok for r in results)
    assert sum(r.held for r in results) >= 35
    # Followed as an ok target: no loss, and the autopilot steers on it...
    assert f.mode is Mode.TRACKING
    assert f.autopilot_command(clock.now_s()) is not None
    assert f.pilot_axes() == frozenset({"roll", "pitch"})
    # ...but nothing of it is kept.
    assert collector.status().count == 0
    # Hidden, it is neither ok nor held: lost.
    feed(f, camera, 10)
    assert f.mode is Mode.LOST


def test_a_target_hidden_briefly_is_reacquired_and_tracking_goes_on() -> None:
    clock = FakeClock()
    camera = Camera(clock, occluded=(20, 26))
    f = flight(clock, params=FlightParams(lost_timeout_s=3.0))
    start(f, camera)
    modes = []
    for _ in range(40):
        feed(f, camera, 1)
        modes.append(f.mode)
    assert Mode.LOST in modes
    assert modes[-1] is Mode.TRACKING


def test_every_tracked_frame_is_published_with_the_mode() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    events: list[Event] = []
    f = flight(clock, publish=events.append)
    start(f, camera)
    feed(f, camera, 5)
    tracked = [e for e in events if isinstance(e, Tracked)]
    assert len(tracked) == 5 and all(e.mode is Mode.TRACKING for e in tracked)
    assert [e.frame.frame_id for e in tracked] == list(range(1, 6))


def test_starting_a_collection_without_a_collector_is_refused() -> None:
    with pytest.raises(CollectionError, match="not set up"):
        flight(FakeClock()).start_collection("x", "y")


def test_bad_flight_params_are_refused() -> None:
    with pytest.raises(ValueError, match="lost_timeout_s"):
        FlightParams(lost_timeout_s=0)
    with pytest.raises(ValueError, match="min_target_px"):
        FlightParams(min_target_px=0)


def test_tracking_in_a_worker_thread_gives_the_same_decisions() -> None:
    clock_a, clock_b = FakeClock(), FakeClock()
    camera_a, camera_b = Camera(clock_a), Camera(clock_b)
    inline = flight(clock_a)
    threaded = flight(clock_b, params=FlightParams(track_in_thread=True))
    start(inline, camera_a)
    start(threaded, camera_b)
    feed(inline, camera_a, 8)
    feed(threaded, camera_b, 8)
    assert threaded.mode is Mode.TRACKING
    assert threaded.last_decision == inline.last_decision


def test_a_camera_that_changes_its_image_size_ends_tracking_with_a_message() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    events: list[Event] = []
    f = flight(clock, publish=events.append)
    start(f, camera)
    feed(f, camera, 2)
    small = Frame(99, clock.now_s(), np.zeros((120, 160, 3), np.uint8))
    assert asyncio.run(f.on_frame(small)) is None
    assert f.mode is Mode.MANUAL
    assert f.autopilot_command(clock.now_s()) is None
    assert any(e.code is NoticeCode.TRACKING_FAILED for e in notices(events))


def test_ending_an_orbit_after_a_stop_makes_go_resume_tracking() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    f = flight(clock)
    start(f, camera)
    f.start_orbit(OrbitPlan(), clock.now_s())
    feed(f, camera, 2)
    f.stop(clock.now_s())
    f.stop_orbit(clock.now_s())
    f.go(clock.now_s())
    assert f.mode is Mode.TRACKING and f.autopilot.orbit is None


def test_a_full_disk_stops_collection_with_a_message_and_tracking_goes_on(
    tmp_path: Path,
) -> None:
    clock = FakeClock()
    camera = Camera(clock)
    events: list[Event] = []
    collector = DatasetCollector(tmp_path, CollectorParams(rate_hz=10.0, psr_threshold=5.0))
    f = flight(clock, collector=collector, publish=events.append)
    start(f, camera)
    f.start_collection("full", "soccer ball")
    feed(f, camera, 4)
    kept = collector.status().count
    assert kept >= 1
    # A real failing write(): this process may not write files over 4 kB for a while.
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (4096, hard))
    try:
        feed(f, camera, 6)
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)
    assert any(e.code is NoticeCode.COLLECTION_FAILED for e in notices(events))
    assert any("Collection stopped" in w for w in f.status().warnings)
    assert not collector.active and collector.status().count == kept
    feed(f, camera, 2)
    assert f.mode is Mode.TRACKING
    assert f.autopilot_command(clock.now_s()) is not None


def test_a_frame_time_that_goes_backwards_is_skipped_by_collection(tmp_path: Path) -> None:
    clock = FakeClock(10.0)
    camera = Camera(clock)
    collector = DatasetCollector(tmp_path, CollectorParams(rate_hz=10.0, psr_threshold=5.0))
    f = flight(clock, collector=collector)
    start(f, camera)
    f.start_collection("clock", "ball")
    feed(f, camera, 4)
    kept = collector.status().count
    old = Frame(500, 1.0, camera.scene.frame(5))  # a camera clock that jumped back

    async def late() -> None:
        await f.on_frame(old)
        await f.flush()

    asyncio.run(late())
    assert collector.status().count == kept
    assert f.mode is Mode.TRACKING and collector.active


class ScriptedDrone:
    """Just enough of a drone for the station's frame pump: a fixed list of frames, no
    telemetry; it counts the commands sent."""

    last_telemetry = None

    def __init__(self, frames: list[Frame]) -> None:
        self._frames = frames
        self.sent: list[Command] = []

    def send(self, command: Command) -> None:
        self.sent.append(command)

    async def frames(self) -> AsyncIterator[Frame]:
        for frame in self._frames:
            yield frame


def test_a_frame_that_cannot_be_flown_on_stops_tracking_and_the_flight_goes_on() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    events: list[Event] = []
    f = flight(clock, publish=events.append)
    start(f, camera)
    good = [camera.next() for _ in range(3)]
    broken = Frame(good[-1].frame_id + 1, math.nan, good[-1].image)  # no capture time
    later = [camera.next() for _ in range(2)]
    drone = ScriptedDrone([*good, broken, *later])
    station = Station(drone, clock, Arbiter(), EventBus(), flight=f)  # type: ignore[arg-type]
    asyncio.run(station.track_frames())
    assert f.mode is Mode.MANUAL
    assert any(e.code is NoticeCode.TRACKING_FAILED for e in notices(events))
    assert f.autopilot_command(clock.now_s()) is None


def feed_flying(f: Flight, camera: Camera, n: int, yaw_rad: float = 0.2) -> None:
    """Frames with telemetry (hovering at 1 m), as a flying drone sends them."""

    async def go() -> None:
        for _ in range(n):
            now_s = camera.clock.now_s()
            telemetry = Telemetry(now_s, DroneState.FLYING, 80.0, 1.0, yaw_rad=yaw_rad)
            await f.on_frame(camera.next(), telemetry)
            await f.flush()

    asyncio.run(go())


def orbiting(
    occluded: tuple[int, int], search_s: float, frames: int, held: tuple[int, int] = (0, 0)
) -> tuple[FakeClock, Camera, Flight, list[FlightNotice]]:
    """An orbit started on a synthetic target hidden during `occluded` frames, flown for
    `frames` frames; the default tracker's ok frames during `held` come back held."""
    clock = FakeClock()
    camera = Camera(clock, occluded=occluded)
    events: list[FlightNotice] = []

    def hear(event: Event) -> None:
        if isinstance(event, FlightNotice):
            events.append(event)

    params = FlightParams(autopilot=AutopilotParams(orbit=OrbitParams(search_s=search_s)))
    f = Flight(lambda: HeldWhile(held), clock, params=params, publish=hear)
    feed_flying(f, camera, 1)
    f.select_target(camera.scene.box(0), SIZE, clock.now_s())
    f.start_orbit(OrbitPlan(), clock.now_s())
    feed_flying(f, camera, frames)
    return clock, camera, f, events


class HeldWhile:
    """The default tracker, whose ok frames (counted from the first update) in
    [first, end) come back held instead."""

    def __init__(self, frames: tuple[int, int]) -> None:
        self._tracker = make_tracker("default", np.random.default_rng(1))
        self._frames = frames
        self._n = 0

    def init(self, image: np.ndarray, box_px: BoxPx) -> TrackResult:  # type: ignore[type-arg]
        return self._tracker.init(image, box_px)

    def update(self, image: np.ndarray) -> TrackResult:  # type: ignore[type-arg]
        self._n += 1
        result = self._tracker.update(image)
        if result.ok and self._frames[0] <= self._n < self._frames[1]:
            return dataclasses.replace(result, ok=False, held=True)
        return result


def test_held_frames_never_end_a_search_only_ok_ones_find_the_target_again() -> None:
    # Hidden during frames 40-50, then seen but held until frame 100.
    clock, camera, f, _ = orbiting((40, 50), search_s=8.0, frames=44, held=(50, 100))
    assert f.mode is Mode.LOST
    while camera.index < 100:  # the search, flown by the loop meanwhile
        feed_flying(f, camera, 1)
        f.autopilot_command(clock.now_s())
    assert f.mode is Mode.LOST  # held frames do not count as found
    for _ in range(40):
        feed_flying(f, camera, 1)
        f.autopilot_command(clock.now_s())
    assert f.mode is Mode.ORBIT


def test_a_target_lost_during_an_orbit_is_searched_for_and_the_orbit_resumes() -> None:
    clock, camera, f, events = orbiting((40, 50), search_s=5.0, frames=44)
    assert f.mode is Mode.LOST
    status = f.status()
    assert status.orbit is not None and status.orbit.phase is OrbitPhase.SEARCHING
    assert status.orbit.search_left_s is not None and 0 < status.orbit.search_left_s <= 5.0
    assert any("searching where it was last seen" in w for w in status.warnings)
    searching = [e.text for e in events if e.code is NoticeCode.ORBIT_SEARCH]
    # (lost 1.3 s in, before the framing was done: said so, not "after 0 degrees")
    assert searching and searching[0].startswith("Lost the target while framing it"), searching
    assert "turning back to where it was last seen" in searching[0]
    # The search flies: the drone has turned left since (yaw 0.5 rad), and it turns back
    # right, to the heading the target was last seen from. The pilot may take over.
    feed_flying(f, camera, 1, yaw_rad=0.5)
    command = f.autopilot_command(clock.now_s())
    assert command is not None and command.yaw_rate is not None and command.yaw_rate < 0
    assert command.roll == 0.0  # not circling
    assert f.pilot_axes() == frozenset({"roll", "pitch", "vz", "yaw_rate"})
    # The target is back: the tracker finds it again, once the search (flown by the
    # loop meanwhile) is back where it saw it.
    for _ in range(40):
        feed_flying(f, camera, 1)
        f.autopilot_command(clock.now_s())
    assert f.mode is Mode.ORBIT
    resumed = f.status().orbit
    assert resumed is not None and resumed.phase is not OrbitPhase.SEARCHING
    assert any(e.code is NoticeCode.ORBIT_RESUMED for e in events)


def test_an_orbit_search_that_finds_nothing_gives_up_saying_why_and_what_to_try() -> None:
    clock, camera, f, events = orbiting((40, 300), search_s=1.0, frames=60)
    assert f.mode is Mode.LOST
    feed_flying(f, camera, 40)
    assert f.mode is Mode.MANUAL and f.autopilot.orbit is None
    assert f.autopilot_command(clock.now_s()) is None
    gave_up = [e.text for e in events if e.code is NoticeCode.ORBIT_GAVE_UP]
    assert gave_up and "not found again in 1 s of searching" in gave_up[0]
    assert "draw a box around it again" in gave_up[0]
    assert any("not found again" in w for w in f.status().warnings)


def test_an_orbit_wider_than_the_limit_is_refused_and_the_mode_stays() -> None:
    clock = FakeClock()
    camera = Camera(clock)
    f = flight(clock)
    start(f, camera)
    with pytest.raises(CommandRejected, match="larger than the 1 m limit"):
        f.start_orbit(OrbitPlan(radius_m=3.0), clock.now_s())
    assert f.mode is Mode.TRACKING and f.autopilot.orbit is None


def test_stopping_the_orbit_during_a_search_ends_the_search_and_hovers() -> None:
    clock, camera, f, _ = orbiting((40, 300), search_s=5.0, frames=44)
    assert f.mode is Mode.LOST and f.status().orbit is not None
    feed_flying(f, camera, 1, yaw_rad=0.5)
    searching = f.autopilot_command(clock.now_s())
    assert searching is not None and searching.yaw_rate != 0.0
    f.stop_orbit(clock.now_s())
    command = f.autopilot_command(clock.now_s())
    assert command is not None and command.as_tuple() == (0.0, 0.0, 0.0, 0.0)
    assert f.status().orbit is None
    assert not any("during the orbit" in w for w in f.status().warnings)


def test_on_simulated_time_each_photo_is_written_in_the_call_so_none_the_rate_asks_for_is_lost(
    tmp_path: Path,
) -> None:
    # Simulated time races on while a worker thread writes: frames then come faster
    # than the disk, and which ones were kept would depend on the machine's load.
    kept = []
    for in_thread in (True, False):
        clock = FakeClock()
        camera = Camera(clock)
        collector = DatasetCollector(
            tmp_path / str(in_thread), CollectorParams(rate_hz=10.0, psr_threshold=5.0)
        )
        f = flight(clock, params=FlightParams(save_in_thread=in_thread), collector=collector)
        start(f, camera)
        f.start_collection("fast", "ball")

        async def burst(f: Flight = f, camera: Camera = camera) -> None:
            for _ in range(30):  # one simulated second, with no wait for the disk
                await f.on_frame(camera.next())
            await f.flush()

        asyncio.run(burst())
        kept.append(collector.status().count)
    threaded, in_call = kept
    assert in_call >= 9  # 10 a second
    assert threaded < in_call
