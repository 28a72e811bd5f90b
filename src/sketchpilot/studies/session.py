"""`StudySession`: a study being flown, judged as it goes (the experimenter's desk).

It runs beside the server (`sketchpilot serve --study NAME`, and every `sketchpilot
study run`): the study's clock starts at the first take-off; every frame's ground truth
goes to the `StudyJudge`, and each target reached is logged into the flight log. The
run ends when every target is reached, at the time limit, or at a crash when the study
says so. Once the run's flight has landed (its log complete), its report
(`sketchpilot report`: flight_path.png, timeline.png, metrics.json) and the study's own
result (study.json) are written into ``DATA/reports/<log name>/``.

`status()` is what the page's study panel shows (`GET /api/study`): the task, the
clock, the targets reached so far and how the run ended.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from pathlib import Path
from typing import Any

from aiohttp import web

from sketchpilot.clock import Clock
from sketchpilot.dataset.store import write_atomic
from sketchpilot.drone.api import Drone, DroneState
from sketchpilot.errors import CollectionError, FlightLogError, LinkLost
from sketchpilot.log.live import FlightLogger
from sketchpilot.log.mcap import LOGS_DIR
from sketchpilot.log.messages import EventKind, FlightEvent, TargetMark
from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.report import FlightMetrics, flight_metrics, write_report
from sketchpilot.sim.config import SimConfig

from .study import Study, StudyJudge, TargetKind

log = logging.getLogger(__name__)

REPORTS_DIR = "reports"
STUDY_JSON = "study.json"


def target_marks(study: Study, config: SimConfig) -> list[TargetMark]:
    """Where the study's targets are in the room (for the flight path figure)."""
    marks = []
    world = config.world
    for target in study.targets:
        if target.kind in (TargetKind.RETURN, TargetKind.TAKEOFF):
            pad = config.start_pose or world.pad_pose
            marks.append(TargetMark(target.name, pad.x_m, pad.y_m, pad.z_m))
        elif target.kind in (TargetKind.WAYPOINT, TargetKind.LAND):
            assert target.x_m is not None and target.y_m is not None
            marks.append(TargetMark(target.name, target.x_m, target.y_m, 0.0))
        else:
            assert target.object is not None
            x, y, z = world.object(target.object).parts[0].pos_m
            marks.append(TargetMark(target.name, x, y, z))
    return marks


class StudySession:
    """One run of a study on a running drone (see the module docstring).

    The simulator's ground truth comes on each frame (`Frame.truth`). start_xy_m:
    where the run starts. image_size_px: the camera's (width, height). report: write the report
    once the run's flight has landed.
    """

    def __init__(
        self,
        study: Study,
        clock: Clock,
        logger: FlightLogger,
        *,
        start_xy_m: tuple[float, float],
        image_size_px: tuple[int, int],
        report: bool = True,
    ) -> None:
        self.study = study
        self._clock = clock
        self._logger = logger
        self._report = report
        self.judge = StudyJudge(study, start_xy_m, image_size_px)
        self.start_s: float | None = None
        self.end_s: float | None = None
        self.end: str | None = None
        self.crashes = 0
        self.log_path: Path | None = None
        self.report_dir: Path | None = None
        self.metrics: FlightMetrics | None = None
        self.finished = asyncio.Event()  # the report is written (or there is none)
        logger.on_close.append(self._on_log_closed)

    # --- the run --------------------------------------------------------------------

    @property
    def running(self) -> bool:
        return self.start_s is not None and self.end is None

    def elapsed_s(self) -> float:
        if self.start_s is None:
            return 0.0
        end_s = self.end_s if self.end_s is not None else self._clock.now_s()
        return end_s - self.start_s

    def begin(self) -> None:
        """Start the study's clock now (done by itself at the first take-off)."""
        if self.start_s is None:
            self.start_s = self._clock.now_s()
            self.log_path = self._logger.path
            self._logger.record_at(
                self.start_s, FlightEvent(EventKind.INFO, f"study: {self.study.name} started")
            )

    def finish(self, why: str) -> None:
        """End the run now (every target reached, the time limit, a crash, the pilot)."""
        if self.end is not None:
            return
        self.end, self.end_s = why, self._clock.now_s()
        if self.log_path is None:
            self.log_path = self._logger.path
        self._logger.record_at(
            self.end_s, FlightEvent(EventKind.INFO, f"study: {self.study.name} ended: {why}")
        )
        if self.log_path is None or self._logger.path != self.log_path:
            self._write_results()  # that flight's log is closed already

    def _check(self, now_s: float) -> None:
        if not self.running:
            return
        if self.study.targets and self.judge.done:
            self.finish("done")
        elif self.start_s is not None and now_s - self.start_s >= self.study.time_limit_s:
            self.finish("time limit")

    async def run(self, drone: Drone) -> None:
        """Judge the drone's frames and watch its telemetry (cancel to stop)."""
        async with asyncio.TaskGroup() as group:
            group.create_task(self._frames(drone))
            group.create_task(self._telemetry(drone))
            group.create_task(self._clock_watch())

    async def _frames(self, drone: Drone) -> None:
        with contextlib.suppress(LinkLost):
            async for frame in drone.frames():
                truth = frame.truth
                if truth is None or not self.running:
                    continue
                event = self.judge.update(truth)
                if event is not None:
                    reached = f"target_reached: {event.name}"
                    self._logger.record_at(
                        truth.time_s,
                        FlightEvent(EventKind.TARGET_REACHED, reached, target=event.name),
                    )
                self._check(self._clock.now_s())

    async def _telemetry(self, drone: Drone) -> None:
        last = None
        with contextlib.suppress(LinkLost):
            async for telemetry in drone.telemetry():
                state = telemetry.state
                if state.airborne and self.start_s is None:
                    self.begin()
                crashed_now = state is DroneState.CRASHED and last is not DroneState.CRASHED
                if crashed_now and self.running:
                    self.crashes += 1
                    if self.study.end_on_crash:
                        self.finish("crash")
                last = state

    async def _clock_watch(self) -> None:
        while True:
            await self._clock.sleep(0.1)
            self._check(self._clock.now_s())

    # --- results --------------------------------------------------------------------

    def _on_log_closed(self, path: Path) -> None:
        if self.end is not None and path == self.log_path:
            self._write_results()

    def _write_results(self) -> None:
        if self.finished.is_set():
            return
        try:
            if self.log_path is not None and self.log_path.exists():
                record = read_flight_log(self.log_path)
                self.report_dir = self.log_path.parent.parent / REPORTS_DIR / self.log_path.stem
                if self._report:
                    self.metrics = write_report(record, self.report_dir)
                else:
                    self.metrics = flight_metrics(record)
                if self._report:
                    text = json.dumps(self.status(), indent=2) + "\n"
                    write_atomic(self.report_dir / STUDY_JSON, text.encode())
        except (FlightLogError, CollectionError, OSError) as exc:
            log.error("the study's report could not be written: %s", exc)
        finally:
            self.finished.set()

    def status(self) -> dict[str, Any]:
        """The study panel's JSON (see the module docstring)."""
        reached = {r.name: r.time_s for r in self.judge.reached}
        start = self.start_s if self.start_s is not None else 0.0
        current = self.judge.current
        return {
            "name": self.study.name,
            "title": self.study.title,
            "description": self.study.description,
            "time_limit_s": self.study.time_limit_s,
            "started": self.start_s is not None,
            "running": self.running,
            "elapsed_s": self.elapsed_s(),
            "end": self.end,
            "crashes": self.crashes,
            "current": None if current is None or not self.study.targets else current.name,
            "targets": [
                {
                    "name": t.name,
                    "reached_s": None if t.name not in reached else reached[t.name] - start,
                }
                for t in self.study.targets
            ],
            "collect": None if self.study.collect is None else self.study.collect.label,
            # Paths inside the data folder: the page is not told where that is.
            "log": None if self.log_path is None else f"{LOGS_DIR}/{self.log_path.name}",
            "report": None
            if self.report_dir is None or not self.finished.is_set()
            else f"{REPORTS_DIR}/{self.report_dir.name}",
        }

    async def handle(self, request: web.Request) -> web.StreamResponse:
        """GET /api/study."""
        return web.json_response(self.status(), headers={"Cache-Control": "no-store"})
