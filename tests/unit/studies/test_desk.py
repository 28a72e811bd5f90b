"""The experimenter's desk on a FakeClock: seating, training, trials, ratings, rules."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from sketchpilot.clock import FakeClock
from sketchpilot.drone.api import DroneState
from sketchpilot.log.live import FlightLogger
from sketchpilot.studies.desk import DeskError, Phase, StudyDesk
from sketchpilot.studies.results import ResultsFile
from sketchpilot.studies.session import StudySession
from sketchpilot.studies.study import load_study


class GroundedDrone:
    """What the desk asks of the simulated drone: its state, and a reset to the pad."""

    def __init__(self) -> None:
        self.resets = 0
        self.last_telemetry: object | None = None

    async def reset(self) -> None:
        self.resets += 1


class Airborne:
    state = DroneState.HOVERING


def make_desk(tmp_path: Path) -> tuple[StudyDesk, GroundedDrone, FakeClock, ResultsFile]:
    study = load_study("study2")
    clock = FakeClock()
    logger = FlightLogger(tmp_path, clock, name="study2-person")
    drone = GroundedDrone()
    results = ResultsFile.of(tmp_path, "study2")

    def new_session() -> StudySession:
        return StudySession(
            study, clock, logger, start_xy_m=(-2.0, 0.0),
            image_size_px=(640, 360), report=False,
        )  # fmt: skip

    desk = StudyDesk(study, clock, drone, results, tmp_path, new_session)  # type: ignore[arg-type]
    return desk, drone, clock, results


def test_a_participant_goes_through_training_trial_and_rating_in_each_condition(
    tmp_path: Path,
) -> None:
    desk, drone, clock, results = make_desk(tmp_path)
    assert desk.phase is Phase.ANONYMOUS and desk.refusal("target") is None
    desk.begin("P01")
    assert desk.phase is Phase.TRAINING and desk.condition is not None
    assert desk.condition.name == "sui" and desk.position == 1
    clock.advance(100.0)
    assert desk.status()["desk"]["training_left_s"] == pytest.approx(200.0)
    with pytest.raises(DeskError, match="no finished trial"):
        desk.rate(3)
    asyncio.run(desk.start_trial())
    assert desk.phase is Phase.TRIAL and drone.resets == 1
    desk.session.begin()
    clock.advance(30.0)
    desk.session.finish("crash")
    desk.session.crashes = 1
    assert desk.status()["desk"]["phase"] == "rating"
    with pytest.raises(ValueError, match="difficulty"):
        desk.rate(0)
    row = desk.rate(3, {"mental": 40, "physical": 10, "temporal": 20, "performance": 60,
                        "effort": 50, "frustration": 70})  # fmt: skip
    assert row.condition == "sui" and row.difficulty == 3 and row.crashes == 1
    assert row.time_s == 180.0 and not row.completed  # a crash counts as the time limit
    assert row.tlx == pytest.approx(250 / 6)
    assert results.read() == [row]
    # The second condition: the joystick, with its own rules for the page.
    assert desk.phase is Phase.TRAINING and desk.condition is not None
    assert desk.condition.name == "joystick" and desk.position == 2
    assert desk.refusal("stroke") and desk.refusal("target") and desk.refusal("stick") is None
    drone.last_telemetry = Airborne()
    with pytest.raises(DeskError, match="land the drone first"):
        asyncio.run(desk.start_trial())
    drone.last_telemetry = None
    asyncio.run(desk.start_trial())
    desk.session.finish("time limit")
    desk.status()
    desk.rate(6)
    assert desk.phase is Phase.DONE and desk.refusal("stroke") is None
    assert [r.condition for r in results.read()] == ["sui", "joystick"]
    with pytest.raises(DeskError, match="every condition"):
        desk.begin("P01")


def test_the_second_participant_starts_with_the_other_condition_unless_chosen(
    tmp_path: Path,
) -> None:
    desk, _, _, results = make_desk(tmp_path)
    desk.begin("P01")
    assert desk.condition is not None and desk.condition.name == "sui"
    results.append(desk._row(2, {}))  # P01's first row, as a rating would write it
    desk.begin("P02")
    assert desk.condition is not None and desk.condition.name == "joystick"
    desk.begin("P03", "joystick")
    assert desk.condition is not None and desk.condition.name == "joystick"
    with pytest.raises(DeskError, match="flown 'sui' already"):
        desk.begin("P01", "sui")
    with pytest.raises(ValueError, match="participant ID"):
        desk.begin("P 01")
