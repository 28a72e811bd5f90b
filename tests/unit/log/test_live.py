"""FlightLogger: a log per flight of a running drone, written as it flies."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from sketchpilot.clock import FakeClock
from sketchpilot.command import Command, PartialCommand
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.decision import decide
from sketchpilot.control.modes import Mode
from sketchpilot.drone.api import CameraInfo, DroneState, Frame, Telemetry
from sketchpilot.errors import LinkLost
from sketchpilot.events import ActionCode, Decision, FlightNotice, NoticeCode, Source, UserAction
from sketchpilot.geometry import Pose
from sketchpilot.latest import Latest
from sketchpilot.log.live import FlightLogger
from sketchpilot.log.messages import CommandSource, EventKind, TargetMark
from sketchpilot.log.reader import read_flight_log
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.sketch import Pad


class FakeDrone:
    """Publishes what the test gives it; records what is sent."""

    def __init__(self) -> None:
        self.camera = CameraInfo(160, 90, 80.0, 10.0)
        self.last_telemetry: Telemetry | None = None
        self.sent: list[Command] = []
        self.requests: list[str] = []
        self._frames: Latest[Frame] = Latest()
        self._telemetry: Latest[Telemetry] = Latest()

    async def connect(self) -> None: ...

    async def close(self) -> None: ...

    async def takeoff(self) -> None:
        self.requests.append("takeoff")

    async def land(self) -> None:
        self.requests.append("land")

    async def emergency(self) -> None:
        self.requests.append("emergency")

    async def reset(self) -> None:
        self.requests.append("reset")

    def send(self, command: Command) -> None:
        self.sent.append(command)

    def frames(self) -> AsyncIterator[Frame]:
        return aiter(self._frames)

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return aiter(self._telemetry)


def fly(logger: FlightLogger, drone: FakeDrone, decision: Decision) -> None:
    """What the station does each tick: send the command, publish the decision."""
    drone.send(decision.command)
    logger.on_event(decision)


def request(logger: FlightLogger, drone: FakeDrone, clock: FakeClock, code: ActionCode) -> None:
    """A take-off or landing through the station: the drone's request, then the event."""
    asyncio.run(drone.takeoff() if code is ActionCode.TAKEOFF else drone.land())
    logger.on_event(UserAction(clock.now_s(), code, "alice pressed " + code.value))


def wall_clock() -> datetime:
    wall_clock.calls += 1  # type: ignore[attr-defined]
    return datetime(2026, 5, 1, 12, 0, tzinfo=UTC) + timedelta(minutes=wall_clock.calls)  # type: ignore[attr-defined]


wall_clock.calls = 0  # type: ignore[attr-defined]


def telemetry(clock: FakeClock, state: DroneState) -> Telemetry:
    return Telemetry(clock.now_s(), state, 80.0, 1.0 if state.airborne else 0.0)


def truth(frame_id: int) -> GroundTruth:
    return GroundTruth(frame_id, frame_id / 10, Pose(0.1 * frame_id, 0.0, 1.0, 0.0), ())


def fly_once(logger: FlightLogger, clock: FakeClock, drone: FakeDrone, *, steps: int) -> None:
    request(logger, drone, clock, ActionCode.TAKEOFF)
    logger.on_telemetry(telemetry(clock, DroneState.TAKING_OFF))
    image = np.zeros((90, 160, 3), np.uint8)
    for i in range(steps):
        clock.advance(0.1)
        command = Command(pitch=0.3 if i % 2 else 0.2)
        fly(logger, drone, Decision(clock.now_s(), command, (Source.PILOT,) * 4, Source.PILOT))
        logger.on_telemetry(telemetry(clock, DroneState.FLYING))
        logger.on_frame(Frame(i, clock.now_s(), image, truth(i)))
    request(logger, drone, clock, ActionCode.LAND)
    clock.advance(0.1)
    logger.on_telemetry(telemetry(clock, DroneState.LANDED))


def test_each_flight_gets_its_own_complete_log_with_every_channel(tmp_path: Path) -> None:
    clock = FakeClock()
    drone = FakeDrone()
    logger = FlightLogger(tmp_path, clock, name="test", wall_clock=wall_clock)
    logger.marks = [TargetMark("ball", 2.5, 0.6, 1.1)]
    logger.on_telemetry(telemetry(clock, DroneState.LANDED))
    assert logger.paths == [] and logger.path is None  # nothing before the first take-off
    fly_once(logger, clock, drone, steps=20)
    assert logger.path is None and len(logger.paths) == 1  # closed once landed
    fly_once(logger, clock, drone, steps=5)
    assert len(logger.paths) == 2 and logger.failure is None
    assert all(
        p.parent == tmp_path / "logs" and p.name.endswith("-test.mcap") for p in logger.paths
    )
    first = read_flight_log(logger.paths[0])
    assert first.complete
    assert len(first.commands) == 20 and len(first.telemetry) == 22 and len(first.truths) == 20
    assert first.thumbnails and [m.value.name for m in first.targets] == ["ball"]
    kinds = [e.value.kind for e in first.events]
    assert kinds[0] is EventKind.TAKEOFF and kinds[-1] is EventKind.LAND
    assert read_flight_log(logger.paths[1]).commands[-1].value.command == Command(pitch=0.2)
    assert drone.requests == ["takeoff", "land", "takeoff", "land"]
    assert len(drone.sent) == 25


def test_commands_are_logged_with_their_source_and_repeats_are_thinned(tmp_path: Path) -> None:
    clock = FakeClock()
    drone = FakeDrone()
    logger = FlightLogger(tmp_path, clock)
    arbiter = Arbiter()
    logger.open(0.0)
    for _ in range(100):  # one second of the same hover at 100 Hz
        clock.advance(0.01)
        fly(logger, drone, decide(arbiter, clock.now_s()))
    arbiter.stroke("alice", Pad.TRANSLATE, Command(pitch=0.4), clock.now_s(), start=True)
    fly(logger, drone, decide(arbiter, clock.now_s()))
    arbiter.end_stroke("alice", Pad.TRANSLATE, clock.now_s())
    clock.advance(0.01)
    tracking = Mode.TRACKING.pilot_axes
    yaw = PartialCommand(yaw_rate=0.2, vz=0.0)
    fly(logger, drone, decide(arbiter, clock.now_s(), yaw, tracking, steering=True))
    arbiter.stop()
    clock.advance(0.01)
    fly(logger, drone, decide(arbiter, clock.now_s(), yaw, tracking, steering=True))
    logger.close()
    commands = read_flight_log(logger.paths[0]).commands
    hovers = [c for c in commands if c.value.command.is_hover]
    assert 10 <= len(hovers) - 1 <= 11  # an unchanged command every 0.1 s
    sources = [c.value.source for c in commands[-3:]]
    assert sources == [CommandSource.PILOT, CommandSource.AUTOPILOT, CommandSource.SAFETY]


def test_a_log_that_cannot_be_created_never_stops_the_flight(tmp_path: Path) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the data folder should be")
    clock = FakeClock()
    drone = FakeDrone()
    logger = FlightLogger(blocker, clock)
    fly_once(logger, clock, drone, steps=3)
    assert logger.paths == [] and logger.failure is not None
    assert "cannot start a flight log" in logger.failure
    assert len(drone.sent) == 3  # the commands still reached the drone


def test_a_bad_log_name_is_refused() -> None:
    with pytest.raises(ValueError, match="log name"):
        FlightLogger(Path("data"), FakeClock(), name="../escape")


def test_run_follows_the_drone_and_closes_the_log_when_the_link_ends(tmp_path: Path) -> None:
    async def scenario() -> Path:
        clock = FakeClock()
        drone = FakeDrone()
        logger = FlightLogger(tmp_path, clock)
        task = asyncio.create_task(logger.run(drone))
        await asyncio.sleep(0)
        drone._telemetry.publish(telemetry(clock, DroneState.FLYING))
        for _ in range(3):
            await asyncio.sleep(0)
        assert logger.path is not None
        drone._telemetry.close(LinkLost("gone"))
        await asyncio.wait_for(task, 5.0)
        assert logger.path is None
        return logger.paths[0]

    record = read_flight_log(asyncio.run(scenario()))
    assert record.complete and len(record.telemetry) == 1


def test_the_flights_notices_and_the_users_actions_become_events_of_their_kind(
    tmp_path: Path,
) -> None:
    clock = FakeClock()
    logger = FlightLogger(tmp_path, clock)
    logger.open(0.0)
    logger.on_event(FlightNotice(0.1, NoticeCode.TOO_CLOSE, "Too close: backing off."))
    logger.on_event(FlightNotice(0.2, NoticeCode.MODE, "Manual flight."))
    logger.on_event(UserAction(0.3, ActionCode.PILOT, "Ada"))
    logger.on_event(UserAction(0.4, ActionCode.SELECT, "Ada selected [1, 2, 30, 40] px"))
    logger.on_event(UserAction(0.5, ActionCode.RESET, "Ada pressed reset"))
    logger.close()
    events = [e.value for e in read_flight_log(logger.paths[0]).events]
    assert [(e.kind, e.message) for e in events] == [
        (EventKind.WARNING, "too_close: Too close: backing off."),
        (EventKind.INFO, "mode: Manual flight."),
        (EventKind.PILOT, "pilot: Ada"),
        (EventKind.TARGET_SELECTED, "select: Ada selected [1, 2, 30, 40] px"),
    ]
