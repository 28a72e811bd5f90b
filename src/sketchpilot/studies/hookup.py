"""`sketchpilot serve --study NAME`: the study's desk in the server, and its routes.

GET /api/study: the study panel's status (`StudyDesk.status`). POST (JSON bodies):
/api/study/participant {"participant": ID, "condition": NAME or null} seats a
participant; /api/study/trial {} starts the trial after the training;
/api/study/rating {"difficulty": 1-7, "tlx": {"mental": 0-100, ...} or null} records
the ratings and the participant's row. A request that cannot be done now answers 409
with {"error": text}; a malformed one 400.
"""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable, Coroutine
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aiohttp import web

from sketchpilot.clock import Clock
from sketchpilot.drone.sim import SimDrone
from sketchpilot.log.live import FlightLogger

from .desk import DeskError, StudyDesk
from .results import ResultsFile
from .session import StudySession, target_marks
from .study import StudyError, load_study

Task = tuple[str, Callable[[], Coroutine[Any, Any, None]]]
Route = tuple[str, Callable[[web.Request], Awaitable[web.StreamResponse]]]
_MAX_BODY_BYTES = 4096


@dataclass(frozen=True, slots=True)
class StudyHookup:
    """What `sketchpilot serve --study` adds to the server: the flight logger, the
    desk's task, its routes (module docstring), and the condition's rule for the page's
    controls."""

    desk: StudyDesk
    flight_logger: FlightLogger
    tasks: tuple[Task, ...]
    routes: tuple[Route, ...]
    posts: tuple[Route, ...]
    refusal: Callable[[str], str | None]

    @property
    def session(self) -> StudySession:
        return self.desk.session


def _no_store(data: dict[str, Any], status: int = 200) -> web.Response:
    return web.json_response(data, status=status, headers={"Cache-Control": "no-store"})


class DeskRoutes:
    """The desk's HTTP handlers (module docstring)."""

    def __init__(self, desk: StudyDesk) -> None:
        self._desk = desk

    async def status(self, request: web.Request) -> web.StreamResponse:
        return _no_store(self._desk.status())

    @staticmethod
    async def _body(request: web.Request) -> dict[str, Any]:
        raw = await request.content.read(_MAX_BODY_BYTES + 1)
        if len(raw) > _MAX_BODY_BYTES:
            raise ValueError("the request is too large")
        try:
            data = json.loads(raw or b"{}")
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise ValueError("the request is not JSON") from None
        if not isinstance(data, dict):
            raise ValueError("the request must be a JSON object")
        return data

    async def _act(
        self, request: web.Request, act: Callable[[dict[str, Any]], Awaitable[None]]
    ) -> web.StreamResponse:
        try:
            await act(await self._body(request))
        except DeskError as exc:
            return _no_store({"error": str(exc)}, 409)
        except (StudyError, ValueError, TypeError) as exc:
            return _no_store({"error": str(exc)}, 400)
        except OSError as exc:
            return _no_store({"error": f"the results could not be written: {exc}"}, 507)
        return _no_store(self._desk.status())

    async def participant(self, request: web.Request) -> web.StreamResponse:
        async def act(body: dict[str, Any]) -> None:
            participant = body.get("participant")
            condition = body.get("condition")
            if not isinstance(participant, str) or not (
                condition is None or isinstance(condition, str)
            ):
                raise ValueError("give the participant's ID (and a condition name or null)")
            self._desk.begin(participant.strip(), condition or None)

        return await self._act(request, act)

    async def trial(self, request: web.Request) -> web.StreamResponse:
        async def act(body: dict[str, Any]) -> None:
            await self._desk.start_trial()

        return await self._act(request, act)

    async def rating(self, request: web.Request) -> web.StreamResponse:
        async def act(body: dict[str, Any]) -> None:
            tlx = body.get("tlx")
            if tlx is not None and not isinstance(tlx, dict):
                raise ValueError("tlx must be an object of the six subscales")
            self._desk.rate(body.get("difficulty"), tlx)

        return await self._act(request, act)


def hook_up_study(
    name_or_path: str,
    drone: SimDrone,
    clock: Clock,
    data_dir: Path,
    *,
    report: bool = True,
) -> StudyHookup:
    """A study's desk for people in the page, on the simulated drone.

    Raises:
        StudyError: no such study, or a study file that is not valid.
        ValueError: the study names an object the room does not have, or sets a start
            of its own (`sketchpilot study run` flies those).
    """
    study = load_study(name_or_path)
    config = drone.config
    for obj in [t.object for t in study.targets if t.object] + (
        [study.collect.object] if study.collect else []
    ):
        if obj not in config.world.names:
            raise ValueError(f"study {study.name!r} names {obj!r}, which the room does not have")
    if study.start is not None:
        raise ValueError(
            f"study {study.name!r} sets its own start: fly it with 'sketchpilot study run'"
        )
    # The study's flight logs and reports stay beside its results table.
    logger = FlightLogger(
        ResultsFile.of(data_dir, study.name).path.parent,
        clock,
        name=f"{study.name}-person",
        metadata={"study": study.name, "pilot": "person", "drone": "sim"},
    )
    logger.marks = target_marks(study, config)
    pad = config.start_pose or config.world.pad_pose

    def new_session() -> StudySession:
        return StudySession(
            study,
            clock,
            logger,
            start_xy_m=(pad.x_m, pad.y_m),
            image_size_px=(config.camera.width_px, config.camera.height_px),
            report=report,
        )

    desk = StudyDesk(
        study, clock, drone, ResultsFile.of(data_dir, study.name), data_dir, new_session
    )
    handlers = DeskRoutes(desk)
    return StudyHookup(
        desk,
        logger,
        tasks=(("study", lambda: desk.run(drone)),),
        routes=(("/api/study", handlers.status),),
        posts=(
            ("/api/study/participant", handlers.participant),
            ("/api/study/trial", handlers.trial),
            ("/api/study/rating", handlers.rating),
        ),
        refusal=desk.refusal,
    )
