"""`StudyDesk`: the experimenter's desk for participants in the page.

`sketchpilot serve --study NAME` runs one. Without a participant it judges every flight
as an anonymous run of the study (a rehearsal: nothing goes into the results). The
researcher enters a participant's ID in the page's study panel; the desk gives that
participant the next condition of a balanced Latin square (`results.py`; the
researcher may pick another), and then, for each condition in turn:

1. TRAINING: the study's training time (the paper's five minutes) counts down; the
   participant practises in that condition's interface; nothing is judged;
2. TRIAL: with the drone landed, "Start the trial" puts the simulated drone back on
   its pad; the study's clock starts at the take-off and the run is judged as
   `StudySession` does;
3. RATING: once the run has ended, the page asks the paper's 7-point difficulty
   rating (and, optionally, the raw NASA-TLX); submitting it appends the participant's
   row to DATA/studies/NAME/results.csv and moves on to the next condition, or DONE.

`refusal` is the condition's rule for the page's messages: the joystick condition
flies with the sticks only (no pads, no selection); a sketch condition without the
selection refuses boxes; a sketch condition refuses the sticks.
"""

from __future__ import annotations

import asyncio
import contextlib
import datetime
import enum
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sketchpilot.clock import Clock
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import LinkLost

from .results import TLX_SCALES, ResultRow, ResultsFile, check_difficulty, next_condition
from .session import StudySession
from .study import Condition, Interface, Study, StudyError

log = logging.getLogger(__name__)


class Phase(enum.Enum):
    ANONYMOUS = "anonymous"  # no participant: each flight is judged as a rehearsal
    TRAINING = "training"
    TRIAL = "trial"
    RATING = "rating"
    DONE = "done"


class DeskError(StudyError):
    """The researcher asked for something the desk cannot do now (a clear message)."""


class StudyDesk:
    """One study's participants in the page (see the module docstring).

    new_session: a fresh StudySession (judge, clock, log) for a run.
    """

    def __init__(
        self,
        study: Study,
        clock: Clock,
        drone: SimDrone,
        results: ResultsFile,
        data_dir: Path,
        new_session: Callable[[], StudySession],
    ) -> None:
        self.study = study
        self._clock = clock
        self._drone = drone
        self._results = results
        self._data_dir = data_dir
        self._new_session = new_session
        self.session = new_session()
        self.phase = Phase.ANONYMOUS
        self.participant: str | None = None
        self.condition: Condition | None = None
        self.position = 0
        self._training_since_s = 0.0
        self._changed = asyncio.Event()

    # --- the researcher's steps -------------------------------------------------------

    def begin(self, participant: str, condition: str | None = None) -> None:
        """A participant sits down: their next condition (counterbalanced unless given).

        Raises:
            DeskError: a trial is running, or the participant has flown every condition.
            ValueError: a bad participant ID or an unknown condition.
        """
        if self.phase is Phase.TRIAL and self.session.end is None:
            raise DeskError("a trial is running: wait until it ends")
        try:
            name, position = next_condition(self.study, self._results, participant)
        except StudyError as exc:
            raise DeskError(str(exc)) from None
        if condition is not None and condition != name:
            self.study.condition(condition)  # raises for an unknown one
            done = {r.condition for r in self._results.read() if r.participant == participant}
            if condition in done:
                raise DeskError(f"{participant} has flown {condition!r} already")
            name, position = condition, len(done) + 1
        self.participant = participant
        self._train(self.study.condition(name), position)

    def _train(self, condition: Condition, position: int) -> None:
        self.condition, self.position = condition, position
        self.phase = Phase.TRAINING
        self._training_since_s = self._clock.now_s()
        log.info(
            "%s: %s, condition %s (%d)", self.study.name, self.participant, condition.name, position
        )

    async def start_trial(self) -> None:
        """Training is over: the drone back on its pad, the judged run starts at take-off.

        Raises:
            DeskError: not in training, or the drone is not on the ground.
        """
        if self.phase is not Phase.TRAINING:
            raise DeskError("start a trial after the training of a participant's condition")
        telemetry = self._drone.last_telemetry
        if telemetry is not None and telemetry.state.airborne:
            raise DeskError("land the drone first: a trial starts from the pad")
        await self._drone.reset()
        self.session = self._new_session()
        self.phase = Phase.TRIAL
        self._changed.set()

    def rate(self, difficulty: object, tlx: dict[str, object] | None = None) -> ResultRow:
        """The participant's ratings of the condition just flown: the row is written.

        Raises:
            DeskError: no trial waiting for its rating.
            ValueError: a rating out of its range.
            OSError: the results could not be written (the ratings can be sent again).
        """
        if self.phase is not Phase.RATING or self.condition is None or self.participant is None:
            raise DeskError("there is no finished trial to rate")
        rating = check_difficulty(difficulty)
        scales = {f"tlx_{s}": _tlx(tlx, s) for s in TLX_SCALES} if tlx else {}
        row = self._row(rating, scales)
        self._results.append(row)
        try:
            name, position = next_condition(self.study, self._results, self.participant)
        except StudyError:
            self.phase = Phase.DONE
        else:
            self._train(self.study.condition(name), position)
        return row

    def _row(self, difficulty: int, scales: dict[str, float | None]) -> ResultRow:
        assert self.condition is not None and self.participant is not None
        session = self.session
        reached = len(session.judge.reached)
        total = len(self.study.targets)
        completed = bool(total) and session.judge.done
        if completed:
            time_s = session.judge.reached[-1].time_s - (session.start_s or 0.0)
        elif total:
            time_s = self.study.time_limit_s
        else:
            time_s = session.elapsed_s()
        metrics = session.metrics
        log_name = ""
        if session.log_path is not None:
            try:  # relative to the data folder, as the analysis reads it
                log_name = session.log_path.relative_to(self._data_dir).as_posix()
            except ValueError:
                log_name = str(session.log_path)
        return ResultRow(
            study=self.study.name,
            participant=self.participant,
            condition=self.condition.name,
            position=self.position,
            pilot="person",
            seed=None,
            targets_total=total,
            targets_reached=reached,
            completed=completed,
            time_s=time_s,
            crashes=session.crashes,
            images=0 if metrics is None else metrics.images,
            coverage=0.0 if metrics is None else metrics.coverage,
            difficulty=difficulty,
            log=log_name,
            recorded_utc=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            **scales,
        )

    # --- the condition's rule for the page ----------------------------------------------

    def refusal(self, kind: str) -> str | None:
        """Why the page's message of `kind` (stroke, stick, target, orbit) is refused in
        this condition, or None."""
        condition = self.condition
        if condition is None or self.phase is Phase.DONE:
            return None
        if condition.interface is Interface.JOYSTICK and kind in ("stroke", "target", "orbit"):
            return f"the {condition.title} condition flies with the sticks only"
        if condition.interface is Interface.SKETCH and kind == "stick":
            return f"the {condition.title} condition flies with the sketch pads"
        if not condition.selection and kind in ("target", "orbit"):
            return f"the {condition.title} condition has no selection"
        return None

    # --- running ----------------------------------------------------------------------

    async def run(self, drone: SimDrone) -> None:
        """Judge the current session; a new trial restarts it (cancel to stop)."""
        while True:
            self._changed.clear()
            judging = asyncio.create_task(self.session.run(drone), name="study session")
            changed = asyncio.create_task(self._changed.wait())
            try:
                await asyncio.wait({judging, changed}, return_when="FIRST_COMPLETED")
            finally:
                for task in (judging, changed):
                    task.cancel()
                    with contextlib.suppress(asyncio.CancelledError, LinkLost):
                        await task

    def status(self) -> dict[str, Any]:
        """The study panel's JSON: the session's, and the desk's own fields."""
        if self.phase is Phase.TRIAL and self.session.end is not None:
            self.phase = Phase.RATING
        out = self.session.status()
        now_s = self._clock.now_s()
        left_s = max(0.0, self.study.training_s - (now_s - self._training_since_s))
        out["desk"] = {
            "phase": self.phase.value,
            "participant": self.participant,
            "condition": None if self.condition is None else _condition_json(self.condition),
            "position": self.position,
            "conditions": [_condition_json(c) for c in self.study.conditions],
            "training_s": self.study.training_s,
            "training_left_s": left_s if self.phase is Phase.TRAINING else None,
            "participants": len(self._results.participants()),
            "tlx_scales": list(TLX_SCALES),
        }
        return out


def _condition_json(condition: Condition) -> dict[str, Any]:
    return {
        "name": condition.name,
        "title": condition.title,
        "interface": condition.interface.value,
        "selection": condition.selection,
        "instructions": condition.instructions,
    }


def _tlx(tlx: dict[str, object], scale: str) -> float | None:
    value = tlx.get(scale)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"NASA-TLX {scale} must be a number 0-100, got {value!r}")
    return float(value)
