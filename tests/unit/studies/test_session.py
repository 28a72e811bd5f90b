"""StudySession: a study judged beside the server, its report once the flight landed."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
from aiohttp.test_utils import make_mocked_request

from sketchpilot.cli import main
from sketchpilot.clock import FakeClock
from sketchpilot.command import Command
from sketchpilot.drone.sim import SimDrone
from sketchpilot.log.live import FlightLogger
from sketchpilot.log.messages import EventKind
from sketchpilot.log.reader import read_flight_log
from sketchpilot.studies.hookup import hook_up_study
from sketchpilot.studies.session import STUDY_JSON, StudySession
from sketchpilot.studies.study import parse_study
from web_fakes import FakeDrone

BACK_HOME = {
    "name": "home",
    "title": "Out and back",
    "description": "Fly 2 m out, then back over the start.",
    "time_limit_s": 30,
    "targets": [{"kind": "return", "radius_m": 0.3, "hold_s": 0.5}],
}


async def settle() -> None:
    for _ in range(20):
        await asyncio.sleep(0)


def session_for(
    tmp_path: Path, study: dict[str, object]
) -> tuple[FakeClock, FakeDrone, FlightLogger, StudySession]:
    clock = FakeClock()
    drone = FakeDrone(clock)

    logger = FlightLogger(tmp_path, clock, name="home")
    session = StudySession(
        parse_study(study), clock, logger, start_xy_m=(0.0, 0.0),
        image_size_px=(320, 180),
    )  # fmt: skip
    return clock, drone, logger, session


async def fly(clock: FakeClock, drone: FakeDrone, command: Command, duration_s: float) -> None:
    drone.send(command)
    for _ in range(round(duration_s / 0.1)):
        clock.advance(0.1)
        drone.step(0.1)
        await settle()


def test_a_run_starts_at_take_off_ends_when_done_and_reports_after_landing(
    tmp_path: Path,
) -> None:
    async def scenario() -> StudySession:
        clock, drone, logger, session = session_for(tmp_path, BACK_HOME)
        tasks = [asyncio.create_task(session.run(drone)), asyncio.create_task(logger.run(drone))]
        await settle()
        await fly(clock, drone, Command.hover(), 1.0)
        assert not session.status()["started"]  # landed: the clock has not started
        await drone.takeoff()
        await fly(clock, drone, Command(pitch=1.0), 2.0)
        assert session.running and session.status()["current"] == "start"
        await fly(clock, drone, Command(pitch=-1.0), 2.0)
        await fly(clock, drone, Command.hover(), 1.0)
        assert session.end == "done" and not session.finished.is_set()
        assert 4.0 < session.elapsed_s() < 5.5
        await drone.land()
        await settle()
        assert session.finished.is_set()
        response = await session.handle(make_mocked_request("GET", "/api/study"))
        shown = json.loads(response.body)  # type: ignore[arg-type]
        assert session.report_dir is not None and session.log_path is not None
        assert shown["report"] == f"reports/{session.report_dir.name}"
        assert shown["log"] == f"logs/{session.log_path.name}"
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        return session

    session = asyncio.run(scenario())
    status = session.status()
    assert status["end"] == "done" and status["targets"][0]["reached_s"] is not None
    assert session.report_dir is not None and session.log_path is not None
    saved = json.loads((session.report_dir / STUDY_JSON).read_text())
    assert saved["targets"] == status["targets"]
    assert (session.report_dir / "flight_path.png").stat().st_size > 1000
    record = read_flight_log(session.log_path)
    assert [e.value.target for e in record.events if e.value.kind is EventKind.TARGET_REACHED] == [
        "start"
    ]


def test_the_time_limit_ends_a_run_that_never_gets_there(tmp_path: Path) -> None:
    async def scenario() -> StudySession:
        clock, drone, logger, session = session_for(tmp_path, {**BACK_HOME, "time_limit_s": 3})
        tasks = [asyncio.create_task(session.run(drone)), asyncio.create_task(logger.run(drone))]
        await settle()
        await drone.takeoff()
        await fly(clock, drone, Command(pitch=1.0), 4.0)
        assert session.end == "time limit"
        assert session.elapsed_s() == 3.0 or 3.0 <= session.elapsed_s() <= 3.2
        logger.close()  # the server stops with the drone still in the air
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        return session

    session = asyncio.run(scenario())
    assert session.finished.is_set() and session.metrics is not None
    assert session.status()["targets"] == [{"name": "start", "reached_s": None}]


def test_serve_refuses_a_study_it_cannot_run_before_starting_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["serve", "--study", "study9", "--data", str(tmp_path)]) == 2
    assert "no study 'study9'" in capsys.readouterr().err
    elsewhere = tmp_path / "piano.toml"
    elsewhere.write_text(
        'name = "piano"\ntime_limit_s = 60\n[[targets]]\nkind = "face"\nobject = "piano"\n'
    )
    assert main(["serve", "--study", str(elsewhere), "--data", str(tmp_path)]) == 2
    assert "'piano', which the room does not have" in capsys.readouterr().err
    own_start = tmp_path / "start.toml"
    own_start.write_text(
        'name = "s"\ntime_limit_s = 60\n[start]\nx_m = 0.0\ny_m = 0.0\n'
        '[[targets]]\nkind = "return"\n'
    )
    with pytest.raises(ValueError, match="study run"):
        hook_up_study(
            str(own_start), SimDrone(clock=FakeClock(), paced=False), FakeClock(), tmp_path
        )
    assert not (tmp_path / "logs").exists() and not (tmp_path / "studies").exists()
