"""The station on a fake clock: one place ticks, decisions say their source per axis,
the buttons go through it, and everything it does is heard on its bus."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from sketchpilot.clock import FakeClock, SimClock, WallClock
from sketchpilot.command import Axis, Command, PartialCommand
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.autopilot import OrbitPlan
from sketchpilot.control.decision import decide
from sketchpilot.control.modes import Mode
from sketchpilot.control.station import Station, StationParams, build_station, tracks_in_thread
from sketchpilot.drone.api import DroneState, Frame
from sketchpilot.errors import CommandRejected
from sketchpilot.events import (
    ActionCode,
    Decision,
    Event,
    EventBus,
    ModeChanged,
    Source,
    UserAction,
)
from sketchpilot.geometry import BoxPx
from sketchpilot.sketch import Pad
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene
from web_fakes import FakeDrone, bare_station

HOVER_AXES = (Source.HOVER,) * 4


class YawingAssist:
    """Tracking that yaws and holds altitude, leaving roll and pitch to the pilot."""

    def __init__(self) -> None:
        self.steering = True
        self.calls: list[str] = []

    def autopilot_command(self, now_s: float) -> PartialCommand | None:
        return PartialCommand(vz=0.0, yaw_rate=0.3)

    def pilot_axes(self) -> frozenset[Axis]:
        return frozenset({Axis.ROLL, Axis.PITCH})

    def select_target(self, box_px: BoxPx, image_size_px: tuple[int, int], now_s: float) -> None:
        self.calls.append("select")

    def stop(self, now_s: float) -> None:
        self.calls.append("stop")

    def go(self, now_s: float) -> None:
        self.calls.append("go")

    def status(self) -> object:
        raise AssertionError("the station never asks for the page's status")


def heard(station: Station) -> list[Event]:
    events: list[Event] = []
    station.bus.subscribe(events.append)
    return events


def test_a_decision_names_the_source_of_every_axis() -> None:
    arbiter = Arbiter()
    assist = PartialCommand(vz=0.0, yaw_rate=0.3)
    axes = frozenset({Axis.ROLL, Axis.PITCH})
    arbiter.stroke("ada", Pad.TRANSLATE, Command(pitch=0.5), 0.0, start=True)
    decision = decide(arbiter, 0.0, assist, axes, steering=True)
    assert decision.command == Command(pitch=0.5, yaw_rate=0.3)
    assert decision.sources == (Source.PILOT, Source.PILOT, Source.AUTOPILOT, Source.AUTOPILOT)
    assert decision.source is Source.PILOT
    assert decision.source_of(Axis.YAW_RATE) is Source.AUTOPILOT
    # The pilot's stroke on the yaw pad is not theirs while tracking: the autopilot's.
    arbiter.stroke("ada", Pad.YAW, Command(yaw_rate=-1.0), 0.0, start=True)
    assert decide(arbiter, 0.0, assist, axes, steering=True).command.yaw_rate == 0.3


def test_stop_and_the_lost_hover_are_safety_and_nobody_commanding_is_hover() -> None:
    arbiter = Arbiter()
    hover = PartialCommand(0.0, 0.0, 0.0, 0.0)
    assert decide(arbiter, 0.0).sources == HOVER_AXES
    assert decide(arbiter, 0.0).source is Source.HOVER
    lost = decide(arbiter, 0.0, hover, steering=False)  # the target lost: hover and search
    assert lost.sources == (Source.SAFETY,) * 4 and lost.source is Source.SAFETY
    arbiter.stop()
    stopped = decide(arbiter, 0.0, PartialCommand(yaw_rate=0.3), steering=True)
    assert stopped.command.is_hover and stopped.source is Source.SAFETY
    assert stopped.source_of(Axis.YAW_RATE) is Source.SAFETY


def test_a_decision_must_have_one_source_per_axis() -> None:
    with pytest.raises(ValueError, match="one Source per axis"):
        Decision(0.0, Command(), (Source.HOVER,) * 3, Source.HOVER)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="finite"):
        Decision(float("nan"), Command(), HOVER_AXES, Source.HOVER)


def test_each_tick_sends_the_merged_command_and_publishes_it() -> None:
    clock = FakeClock(5.0)
    drone = FakeDrone(clock)
    assist = YawingAssist()
    station = bare_station(drone, clock, assist=assist)
    events = heard(station)
    decision = station.tick(clock.now_s())
    assert drone.command == Command(yaw_rate=0.3) and drone.commands_sent == 1
    assert events == [decision] and decision.source is Source.AUTOPILOT
    assert station.last_decision is decision


def test_stop_hovers_at_once_and_land_and_emergency_hover_before_the_drone_hears() -> None:
    async def scenario() -> None:
        clock = FakeClock()
        drone = FakeDrone(clock)
        assist = YawingAssist()
        station = bare_station(drone, clock, assist=assist)
        events = heard(station)
        await station.takeoff("ada")
        station.tick(clock.now_s())
        assert drone.command == Command(yaw_rate=0.3)
        sent = drone.commands_sent
        station.stop("ada")
        assert drone.commands_sent == sent + 1 and drone.command.is_hover
        # The take-off ended any stop for the assist too (go), then stop.
        assert assist.calls == ["go", "stop"] and station.arbiter.stopped
        station.go("ada")
        assert not station.arbiter.stopped and assist.calls == ["go", "stop", "go"]
        for button, request in ((station.land, "land"), (station.emergency, "emergency")):
            station.arbiter.go()
            station.tick(clock.now_s())
            before = len(events)
            await button("ada")
            decision, action = events[before:]
            # The hover went out before the drone was asked, and the bus heard both.
            assert isinstance(decision, Decision) and decision.command.is_hover
            assert isinstance(action, UserAction) and action.code.value == request
            assert drone.calls[-1] == request
        actions = [e.code for e in events if isinstance(e, UserAction)]
        assert actions == [
            ActionCode.TAKEOFF,
            ActionCode.STOP,
            ActionCode.GO,
            ActionCode.LAND,
            ActionCode.EMERGENCY,
        ]
        assert drone.state is DroneState.EMERGENCY

    asyncio.run(scenario())


def test_a_refused_request_changes_nothing_and_is_not_published() -> None:
    async def scenario() -> None:
        clock = FakeClock()
        drone = FakeDrone(clock)
        station = bare_station(drone, clock)
        events = heard(station)
        with pytest.raises(CommandRejected, match="nothing to reset"):
            await station.reset("ada")
        with pytest.raises(CommandRejected, match="orbiting is not available"):
            station.stop_orbit()
        assert events == []

    asyncio.run(scenario())


def test_a_selection_never_ends_a_stop_and_is_published_with_who_made_it() -> None:
    clock = FakeClock()
    drone = FakeDrone(clock)
    assist = YawingAssist()
    station = bare_station(drone, clock, assist=assist)
    events = heard(station)
    station.stop("ada")
    station.select_target(BoxPx(10, 20, 30, 40), (320, 180), "ada")
    assert station.arbiter.stopped and assist.calls == ["stop", "select"]
    action = events[-1]
    assert isinstance(action, UserAction) and action.code is ActionCode.SELECT
    assert action.text == "ada selected [10, 20, 30, 40] px"


def test_a_built_station_tracks_frames_and_flies_each_new_decision_at_once() -> None:
    scene = SyntheticScene(
        SyntheticParams(
            n_frames=20,
            scale_end=1.0,
            width_px=320,
            height_px=180,
            path_px=(4.0, 2.0),
            pan_px_per_frame=0.0,
            radius_px=20.0,
        ),
        np.random.default_rng(3),
    )

    async def scenario() -> None:
        clock = FakeClock()
        drone = FakeDrone(clock)
        station = build_station(drone, clock, tracker_seed=1)
        assert station.flight is not None and station.assist is station.flight
        events = heard(station)
        drone.publish()  # landed
        with pytest.raises(CommandRejected, match="on the ground: take off, then start"):
            station.start_orbit(OrbitPlan())
        await station.takeoff("ada")
        await station.on_frame(Frame(0, clock.now_s(), scene.frame(0)), drone.last_telemetry)
        station.select_target(scene.box(0), (320, 180), "ada")
        sent = drone.commands_sent
        for index in range(1, 6):
            clock.advance(1 / 30)
            frame = Frame(index, clock.now_s(), scene.frame(index))
            await station.on_frame(frame, drone.last_telemetry)
            # The frame's decision went out with it, not at the next tick of the grid.
            assert drone.commands_sent == sent + index
            assert station.last_decision.source is Source.AUTOPILOT
        modes = [e.mode for e in events if isinstance(e, ModeChanged)]
        assert modes == [Mode.TRACKING]
        assert len([e for e in events if isinstance(e, Decision)]) == 5
        station.stop("ada")
        with pytest.raises(CommandRejected, match="press Go"):
            station.start_orbit(OrbitPlan())
        station.go("ada")
        station.start_orbit(OrbitPlan())
        assert station.flight.mode is Mode.ORBIT
        await station.land("ada")  # latches the stop too: Go would fly nothing there
        assert station.arbiter.stopped
        with pytest.raises(CommandRejected, match="on the ground: take off, then start"):
            station.start_orbit(OrbitPlan())

    asyncio.run(scenario())


def test_an_unassisted_station_has_no_flight_and_refuses_orbits() -> None:
    clock = FakeClock()
    station = build_station(FakeDrone(clock), clock, StationParams(assisted=False))
    assert station.flight is None and station.assist is None
    with pytest.raises(CommandRejected, match="no tracking"):
        station.start_collection("ball", "ball")
    with pytest.raises(ValueError, match="control_rate_hz"):
        StationParams(control_rate_hz=0.0)


def test_a_failing_listener_never_stops_the_others_or_the_publisher() -> None:
    bus = EventBus()
    heard_by_second: list[Event] = []

    def broken(event: Event) -> None:
        raise RuntimeError("a broken page")

    bus.subscribe(broken)
    stop_hearing = bus.subscribe(heard_by_second.append)
    event = UserAction(0.0, ActionCode.GO, "ada pressed go")
    bus.publish(event)
    bus.publish(event)
    assert heard_by_second == [event, event]
    stop_hearing()
    bus.publish(event)
    assert len(heard_by_second) == 2


def test_only_the_learned_tracker_on_real_time_tracks_in_a_thread() -> None:
    wall, sim = WallClock(), SimClock()
    assert tracks_in_thread("default", wall) and tracks_in_thread("learned", wall)
    assert not tracks_in_thread("filter", wall) and not tracks_in_thread("paper", wall)
    # On simulated time a frame is tracked before time moves on, whatever the tracker.
    assert not tracks_in_thread("default", sim) and not tracks_in_thread("learned", sim)
