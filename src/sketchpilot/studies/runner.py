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
from sketchpilot.errors import FlightLogError, LinkLost, SketchpilotError
from sketchpilot.log.live import FlightLogger
from sketchpilot.log.messages import TargetMark
from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.report import write_report
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.truth import Pose
from sketchpilot.web.auth import Auth, new_token
from sketchpilot.web.cli import ServeOptions, serve

from .cockpit import Cockpit, PilotError
from .pilots import make_pilot
from .study import Study, StudyJudge, TargetKind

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


def target_marks(study: Study, config: SimConfig) -> list[TargetMark]:
    """Where the study's targets are in the room (for the flight path figure)."""
    marks = []
    world = config.world
    for target in study.targets:
        if target.kind is TargetKind.RETURN:
            pad = config.start_pose or world.pad_pose
            marks.append(TargetMark("start", pad.x_m, pad.y_m, pad.z_m))
        else:
            assert target.object is not None
            obj = world.object(target.object)
            x, y, z = obj.parts[0].pos_m
            marks.append(TargetMark(target.name, x, y, z))
    return marks


async def run_study(
    study: Study,
    pilot_name: str,
    *,
    seed: int = 0,
    data_dir: Path,
    sim_config: SimConfig | None = None,
    report: bool = True,
) -> StudyResult:
    """One run of `study` by the pilot called `pilot_name` (see the module docstring).

    Raises:
        ValueError: an unknown pilot, a negative seed, or a study naming an object the
            room does not have.
        SketchpilotError: the simulator or the server could not start.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"the seed must be a whole number >= 0, got {seed!r}")
    pilot = make_pilot(pilot_name, seed)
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
        metadata={"study": study.name, "pilot": pilot_name, "seed": str(seed), "drone": "sim"},
        truth_for=drone.truth_for,
    )
    logger.marks = target_marks(study, config)
    pad = config.start_pose or config.world.pad_pose
    start_xy = (pad.x_m, pad.y_m)
    judge = StudyJudge(study, start_xy, (config.camera.width_px, config.camera.height_px))
    watch = _Watch(drone, judge, logger)
    options = ServeOptions("127.0.0.1", 0, Auth(new_token(), frozenset()), 0.5, data_dir)
    ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
    server = asyncio.create_task(
        serve(
            DroneHandle(drone, lambda: drone.last_truth),
            options,
            clock,
            out=io.StringIO(),
            on_ready=ready.set_result,
            flight_logger=logger,
            tasks=[("study judge", watch.run)],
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
        await cockpit.open()
        start_s = clock.now_s()
        flying = asyncio.create_task(pilot.fly(study, cockpit, start_xy), name="pilot")
        end = await _supervise(study, clock, flying, judge, watch, start_s)
        end_s = clock.now_s()
        flying.cancel()
        with contextlib.suppress(asyncio.CancelledError, SketchpilotError):
            await flying
        gate.set()
        await _land(cockpit, drone, clock)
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
    return _result(study, pilot_name, seed, judge, watch, logger, start_s, end_s, end, report)


class _Watch:
    """The experimenter: judges every frame and counts crashes."""

    def __init__(self, drone: SimDrone, judge: StudyJudge, logger: FlightLogger) -> None:
        self._drone = drone
        self._judge = judge
        self._logger = logger
        self.crashes = 0
        self.crashed = False

    async def run(self) -> None:
        async with asyncio.TaskGroup() as group:
            group.create_task(self._frames())
            group.create_task(self._telemetry())

    async def _frames(self) -> None:
        with contextlib.suppress(LinkLost):
            async for frame in self._drone.frames():
                truth = self._drone.truth_for(frame.frame_id)
                if truth is None:
                    continue
                event = self._judge.update(truth)
                if event is not None:
                    self._logger.record_event(truth.time_s, "target_reached", event.name)

    async def _telemetry(self) -> None:
        last = None
        with contextlib.suppress(LinkLost):
            async for telemetry in self._drone.telemetry():
                if telemetry.state is DroneState.CRASHED and last is not DroneState.CRASHED:
                    self.crashes += 1
                    self.crashed = True
                last = telemetry.state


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
    study: Study,
    clock: SimClock,
    flying: asyncio.Task[None],
    judge: StudyJudge,
    watch: _Watch,
    start_s: float,
) -> str:
    while True:
        if study.targets and judge.done:
            return "done"
        if watch.crashed and study.end_on_crash:
            return "crash"
        if clock.now_s() - start_s >= study.time_limit_s:
            return "time limit"
        if flying.done():
            exc = flying.exception() if not flying.cancelled() else None
            if exc is not None and not isinstance(exc, SketchpilotError):
                raise exc
            return f"pilot gave up: {exc}" if exc is not None else "pilot finished"
        await clock.sleep(0.05)


async def _land(cockpit: Cockpit, drone: SimDrone, clock: SimClock) -> None:
    """The pilot lands at the end of the run (a crashed drone stays where it is)."""
    telemetry = drone.last_telemetry
    if telemetry is None or not telemetry.state.airborne:
        return
    try:
        cockpit.release()
        cockpit.button("land")
        await cockpit.flush()
    except PilotError as exc:
        log.warning("could not land from the page: %s", exc)
        with contextlib.suppress(SketchpilotError):
            await drone.land()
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


def _result(
    study: Study,
    pilot: str,
    seed: int,
    judge: StudyJudge,
    watch: _Watch,
    logger: FlightLogger,
    start_s: float,
    end_s: float,
    end: str,
    report: bool,
) -> StudyResult:
    reached = {r.name: r.time_s - start_s for r in judge.reached}
    targets = tuple(TargetTime(t.name, reached.get(t.name)) for t in study.targets)
    completed = bool(study.targets) and judge.done
    duration_s = (
        (max(reached.values()) if completed else study.time_limit_s)
        if study.targets
        else (end_s - start_s)
    )
    log_path = logger.paths[-1] if logger.paths else None
    images, coverage, distance_m, report_dir = 0, 0.0, 0.0, None
    if log_path is not None:
        try:
            record = read_flight_log(log_path)
            if report:
                report_dir = log_path.parent.parent / REPORTS_DIR / log_path.stem
                metrics = write_report(record, report_dir)
            else:
                from sketchpilot.log.report import flight_metrics

                metrics = flight_metrics(record)
            images, coverage, distance_m = metrics.images, metrics.coverage, metrics.distance_m
        except FlightLogError as exc:
            log.error("the run's flight log cannot be read: %s", exc)
    return StudyResult(
        study=study.name,
        pilot=pilot,
        seed=seed,
        targets=targets,
        crashes=watch.crashes,
        duration_s=duration_s,
        images=images,
        coverage=coverage,
        distance_m=distance_m,
        completed=completed,
        end=end,
        log=log_path,
        report=report_dir,
    )


def run_study_sync(study: Study, pilot: str, **kwargs: Any) -> StudyResult:
    """`run_study` in a fresh event loop (for the command line and scripts)."""
    return asyncio.run(run_study(study, pilot, **kwargs))


__all__ = ["StudyResult", "TargetTime", "run_study", "run_study_sync", "study_config"]
