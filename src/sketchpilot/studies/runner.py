"""Run a study in the simulator, faster than real time, through the real web server.

`run_study` composes what `sketchpilot serve` runs (the same `serve`: drone, 100 Hz
loop, tracking, orbit, collection, flight log, web server on 127.0.0.1) on a stepped
simulator and a `SimClock`, so the whole server lives on simulated time. A scripted
pilot (`pilots.py`) opens the page and its WebSocket as a browser does and flies the
study. A `StudyJudge` watches every frame's ground truth, as an experimenter would,
and logs each target reached into the flight log. The run ends when every target is
reached, at the time limit, or at a crash when the study says so; the pilot then lands
and the run's report (`sketchpilot report`) is written beside its log.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import io
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sketchpilot.clock import SimClock
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import SketchpilotError
from sketchpilot.geometry import Pose
from sketchpilot.log.live import FlightLogger
from sketchpilot.sim.config import SimConfig
from sketchpilot.web.auth import Auth, new_token
from sketchpilot.web.cli import ServeOptions, serve

from .cockpit import Cockpit, PilotError
from .pilots import PILOTS, make_pilot, pilot_for
from .session import StudySession, target_marks
from .study import Condition, Study, StudyError

log = logging.getLogger(__name__)

REPORTS_DIR = "reports"
_LAND_TIMEOUT_S = 20.0
_START_TIMEOUT_S = 60.0


@dataclass(frozen=True, slots=True)
class TargetTime:
    name: str
    reached_s: float | None  # seconds from the start of the run


@dataclass(frozen=True, slots=True)
class StudyResult:
    """What one run achieved; duration_s is the time to complete the task (the time
    limit when it was not completed)."""

    study: str
    pilot: str
    seed: int
    condition: str
    targets: tuple[TargetTime, ...]
    crashes: int
    duration_s: float
    images: int
    coverage: float
    distance_m: float
    completed: bool
    end: str  # "done", "time limit", "crash" or "pilot gave up: ..."
    log: Path | None
    report: Path | None

    @property
    def targets_total(self) -> int:
        return len(self.targets)

    @property
    def targets_reached(self) -> int:
        return sum(t.reached_s is not None for t in self.targets)

    def to_json(self) -> dict[str, Any]:
        return {
            "study": self.study,
            "pilot": self.pilot,
            "seed": self.seed,
            "condition": self.condition,
            "targets_total": self.targets_total,
            "targets_reached": self.targets_reached,
            "targets": [{"name": t.name, "reached_s": t.reached_s} for t in self.targets],
            "crashes": self.crashes,
            "duration_s": self.duration_s,
            "images": self.images,
            "coverage": self.coverage,
            "distance_m": self.distance_m,
            "completed": self.completed,
            "end": self.end,
            "log": None if self.log is None else str(self.log),
            "report": None if self.report is None else str(self.report),
        }


def study_config(study: Study, seed: int, base: SimConfig | None = None) -> SimConfig:
    """The simulator's configuration for a run: the study's start, the run's seed."""
    config = base if base is not None else SimConfig()
    start = None
    if study.start is not None:
        start = Pose(study.start.x_m, study.start.y_m, 0.01, math.radians(study.start.yaw_deg))
    return dataclasses.replace(config, seed=seed, start_pose=start)


async def run_study(
    study: Study,
    pilot_name: str,
    *,
    seed: int = 0,
    data_dir: Path,
    sim_config: SimConfig | None = None,
    report: bool = True,
    condition: str | None = None,
    ideal: bool = False,
) -> StudyResult:
    """One run of `study` by the pilot called `pilot_name` (see the module docstring),
    in the study's `condition` (default: the first one that pilot's interface flies),
    as participant number `seed`; `ideal`: a pilot with no perceptual delay and no
    misjudged distances (the system's own regression runs).

    Raises:
        ValueError: an unknown pilot or condition, a condition flown with another
            interface, a negative seed, or a study naming an object the room does not
            have.
        SketchpilotError: the simulator or the server could not start.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"the seed must be a whole number >= 0, got {seed!r}")
    chosen = condition_for(study, pilot_name, condition)
    pilot = make_pilot(pilot_name, seed, selection=chosen.selection, ideal=ideal)
    config = study_config(study, seed, sim_config)
    for name in [t.object for t in study.targets if t.object] + (
        [study.collect.object] if study.collect else []
    ):
        if name not in config.world.names:
            raise ValueError(f"study {study.name!r} names {name!r}, which the room does not have")
    clock = SimClock()
    drone = SimDrone(config, clock=clock, paced=False)
    gate = asyncio.Event()
    gate.set()

    async def advance(t_s: float) -> None:
        await gate.wait()  # the pilot is acting: time stands still
        await drone.advance_to(t_s)

    clock.set_advance(advance)
    logger = FlightLogger(
        data_dir,
        clock,
        name=f"{study.name}-{pilot_name}",
        metadata={
            "study": study.name,
            "pilot": pilot_name,
            "seed": str(seed),
            "condition": chosen.name,
            "drone": "sim",
        },
    )
    logger.marks = target_marks(study, config)
    pad = config.start_pose or config.world.pad_pose
    start_xy = (pad.x_m, pad.y_m)
    session = StudySession(
        study,
        clock,
        logger,
        start_xy_m=start_xy,
        image_size_px=(config.camera.width_px, config.camera.height_px),
        report=report,
    )
    options = ServeOptions("127.0.0.1", 0, Auth(new_token(), frozenset()), 0.5, data_dir)
    ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
    server = asyncio.create_task(
        serve(
            DroneHandle(drone),
            options,
            clock,
            out=io.StringIO(),
            on_ready=ready.set_result,
            flight_logger=logger,
            tasks=[("study", lambda: session.run(drone))],
            routes=[("/api/study", session.handle)],
            tracker_seed=seed,
        ),
        name="study server",
    )
    ticker: asyncio.Task[None] | None = None
    cockpit: Cockpit | None = None
    try:
        link = await _started(server, ready)
        gate.clear()  # time starts with the pilot's first turn: runs repeat for a seed
        ticker = asyncio.create_task(clock.run(), name="simulated time")
        cockpit = Cockpit(link, clock, lambda: drone.last_truth)
        cockpit.hold = gate
        cockpit.over = lambda: session.end is not None
        await cockpit.open()
        flying = asyncio.create_task(pilot.fly(study, cockpit, start_xy), name="pilot")
        await _supervise(session, flying, (ticker, server))
        await _land(cockpit, drone, clock, gate)
    finally:
        gate.set()
        if cockpit is not None:
            await cockpit.close()
        server.cancel()
        with contextlib.suppress(asyncio.CancelledError, SketchpilotError):
            await server
        if ticker is not None:
            ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError, SketchpilotError):
                await ticker
        await drone.close()
    return _result(session, pilot_name, seed, chosen.name)


def condition_for(study: Study, pilot_name: str, name: str | None) -> Condition:
    """The condition a run is flown in (see `run_study`). Raises ValueError."""
    if name is not None:
        try:
            chosen = study.condition(name)
        except StudyError as exc:
            raise ValueError(str(exc)) from None
        if pilot_for(chosen) != pilot_name:
            raise ValueError(
                f"condition {name!r} is flown with the {pilot_for(chosen)} pilot, "
                f"not the {pilot_name} pilot"
            )
        return chosen
    for chosen in sorted(study.conditions, key=lambda c: not c.selection):
        if pilot_for(chosen) == pilot_name:
            return chosen
    if pilot_name not in PILOTS:
        raise ValueError(f"unknown pilot {pilot_name!r}: choose one of {', '.join(PILOTS)}")
    raise ValueError(f"study {study.name!r} has no condition for the {pilot_name} pilot")


async def _started(server: asyncio.Task[int], ready: asyncio.Future[str]) -> str:
    waiting: set[asyncio.Future[Any]] = {server, ready}
    done, _ = await asyncio.wait(waiting, timeout=_START_TIMEOUT_S, return_when="FIRST_COMPLETED")
    if ready in done:
        return ready.result()
    if server in done:
        server.result()  # raises why it stopped
        raise SketchpilotError("the study's web server stopped before it was ready")
    raise SketchpilotError(f"the simulator and server did not start in {_START_TIMEOUT_S:g} s")


async def _supervise(
    session: StudySession,
    flying: asyncio.Task[None],
    machinery: tuple[asyncio.Task[None], asyncio.Task[int]],
) -> None:
    """Wait until the pilot stops: at the first turn after the run ended (time held
    from then on, so runs repeat), or because it finished or gave up, which ends the
    run too. The simulator or the server stopping ends it with their error."""
    done, _ = await asyncio.wait({flying, *machinery}, return_when="FIRST_COMPLETED")
    for task in machinery:
        if task in done:
            exc = None if task.cancelled() else task.exception()
            raise SketchpilotError(f"the study stopped: {exc or 'the simulator stopped'}")
    exc = flying.exception() if not flying.cancelled() else None
    if exc is not None and not isinstance(exc, SketchpilotError):
        raise exc
    if session.end is None:
        session.begin()
        session.finish(f"pilot gave up: {exc}" if exc is not None else "pilot finished")


async def _land(cockpit: Cockpit, drone: SimDrone, clock: SimClock, gate: asyncio.Event) -> None:
    """The pilot lands at the end of the run (a crashed drone stays where it is)."""
    telemetry = drone.last_telemetry
    if telemetry is None or not telemetry.state.airborne:
        gate.set()
        return
    try:
        cockpit.release()
        cockpit.button("land")
        await cockpit.flush()
    except PilotError as exc:
        log.warning("could not land from the page: %s", exc)
        with contextlib.suppress(SketchpilotError):
            await drone.land()
    gate.set()
    deadline_s = clock.now_s() + _LAND_TIMEOUT_S
    while clock.now_s() < deadline_s:
        telemetry = drone.last_telemetry
        if (
            telemetry is not None
            and not telemetry.state.airborne
            and (telemetry.state is not DroneState.LANDING)
        ):
            return
        await clock.sleep(0.1)


def _result(session: StudySession, pilot: str, seed: int, condition: str) -> StudyResult:
    study = session.study
    start_s = session.start_s if session.start_s is not None else 0.0
    reached = {r.name: r.time_s - start_s for r in session.judge.reached}
    targets = tuple(TargetTime(t.name, reached.get(t.name)) for t in study.targets)
    completed = bool(study.targets) and session.judge.done
    if not study.targets:
        duration_s = session.elapsed_s()
    else:
        duration_s = max(reached.values()) if completed else study.time_limit_s
    metrics = session.metrics
    report_written = (
        session.report_dir is not None and (session.report_dir / "metrics.json").exists()
    )
    return StudyResult(
        study=study.name,
        pilot=pilot,
        seed=seed,
        condition=condition,
        targets=targets,
        crashes=session.crashes,
        duration_s=duration_s,
        images=0 if metrics is None else metrics.images,
        coverage=0.0 if metrics is None else metrics.coverage,
        distance_m=0.0 if metrics is None else metrics.distance_m,
        completed=completed,
        end=session.end or "not started",
        log=session.log_path,
        report=session.report_dir if report_written else None,
    )


def run_study_sync(study: Study, pilot: str, **kwargs: Any) -> StudyResult:
    """`run_study` in a fresh event loop (for the command line and scripts)."""
    return asyncio.run(run_study(study, pilot, **kwargs))


__all__ = [
    "StudyResult",
    "TargetTime",
    "condition_for",
    "run_study",
    "run_study_sync",
    "study_config",
]
