"""`FlightLogger`: a flight log for every flight of a running drone.

`sketchpilot serve`, `sketchpilot collect` and `sketchpilot study run` compose it
beside the station. It only listens:

- `on_event` hears the station's bus (`sketchpilot.events`): each tick's `Decision`
  is logged with its source (pilot, autopilot or safety), each change at once and an
  unchanged one every 0.1 s; the flight's tracking results, mode and notices, and the
  users' actions (who pilots, selections, stop and go; take-off, landing and emergency
  requests) become the log's events.
- `run(drone)` follows the telemetry and the camera: a new MCAP file is opened in
  ``DATA/logs/`` when the drone leaves the ground and closed once it has landed again
  (or been reset after a crash), so each flight gets its own log. Frames give the
  thumbnails and, on the simulator, the ground truth.
- Through `LoggedCollector`, it is the sink of the dataset samples.
- `marks` (a study's targets, say) are written into every log it opens; `record_at`
  adds events such as "target reached".

Like `LogRecorder`, nothing here raises into the flight: a log that cannot be created
or written is reported once through `failure` and the flight goes on.
"""

from __future__ import annotations

import asyncio
import enum
import logging
from collections.abc import AsyncIterator, Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Unpack

from sketchpilot.clock import Clock
from sketchpilot.command import Command
from sketchpilot.dataset.collector import CollectorParams, DatasetCollector, SampleContext
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import Drone, DroneState, Frame, Telemetry
from sketchpilot.errors import FlightLogError, LinkLost
from sketchpilot.events import (
    ActionCode,
    Decision,
    Event,
    FlightNotice,
    ModeChanged,
    NoticeCode,
    Source,
    Tracked,
    UserAction,
)
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.tracker import TrackResult

from .mcap import FlightLog, flight_log_path
from .messages import CommandSource, EventKind, FlightEvent, TargetMark
from .recorder import LogRecorder

log = logging.getLogger(__name__)

# An unchanged command is logged again after this long (changes are logged at once).
COMMAND_REPEAT_S = 0.1
# The log's three sources: a tick nobody commands is a hover, which the log counts as
# safety (a lapsed stroke, or nothing asked).
_LOGGED_SOURCE = {
    Source.PILOT: CommandSource.PILOT,
    Source.AUTOPILOT: CommandSource.AUTOPILOT,
    Source.SAFETY: CommandSource.SAFETY,
    Source.HOVER: CommandSource.SAFETY,
}
# The users' actions as the log's events (reset is not logged).
_ACTION_EVENTS = {
    ActionCode.TAKEOFF: FlightEvent(EventKind.TAKEOFF, "take-off requested"),
    ActionCode.LAND: FlightEvent(EventKind.LAND, "landing requested"),
    ActionCode.EMERGENCY: FlightEvent(EventKind.WARNING, "emergency: motors cut"),
}
_ACTION_KINDS = {ActionCode.PILOT: EventKind.PILOT, ActionCode.SELECT: EventKind.TARGET_SELECTED}
_NOTICE_KINDS = {
    NoticeCode.TOO_CLOSE: EventKind.WARNING,
    NoticeCode.LINK_LOST: EventKind.WARNING,
    NoticeCode.COLLECTION_FAILED: EventKind.WARNING,
}


def utc_now() -> datetime:
    """The wall-clock time, for log file names (pass another callable in tests)."""
    return datetime.now(UTC)


class FlightLogger:
    """One log per flight (see the module docstring).

    data_dir: the data folder (logs go to ``data_dir/logs``). clock: the flight's clock.
    name: the log names' suffix (letters, digits, '.', '_', '-'). metadata: stored in
    every log. wall_clock: the wall-clock start of each log, for its file name. The
    simulator's ground truth, recorded beside each frame, comes on the frame itself.

    Raises:
        ValueError: a name that cannot be part of a file name.
    """

    def __init__(
        self,
        data_dir: Path,
        clock: Clock,
        *,
        name: str = "flight",
        metadata: dict[str, str] | None = None,
        wall_clock: Callable[[], datetime] = utc_now,
    ) -> None:
        flight_log_path(Path(data_dir), datetime(2000, 1, 1, tzinfo=UTC), name)  # checks name
        self.data_dir = Path(data_dir)
        self._clock = clock
        self._name = name
        self.metadata = dict(metadata or {})
        self._wall_clock = wall_clock
        self.marks: list[TargetMark] = []
        self.paths: list[Path] = []
        # Called with each log's path once it is closed (complete, or cut by a failure).
        self.on_close: list[Callable[[Path], None]] = []
        self.failure: str | None = None
        self._recorder: LogRecorder | None = None
        self._mode: enum.Enum | None = None  # the flight's, from its ModeChanged events
        self._flew = False  # the open log's drone has left the ground
        self._last_command: tuple[float, Command, CommandSource] | None = None

    # --- composition ----------------------------------------------------------------

    def on_event(self, event: Event) -> None:
        """Hear one of the station's events (subscribe this to its bus)."""
        if isinstance(event, Decision):
            self.on_command(event.command, _LOGGED_SOURCE[event.source])
        elif isinstance(event, Tracked):
            if self._recorder is not None:
                self._recorder.record_track(event.frame, event.result, event.mode)
        elif isinstance(event, ModeChanged):
            self._mode = event.mode
        elif isinstance(event, FlightNotice):
            kind = _NOTICE_KINDS.get(event.code, EventKind.INFO)
            self.record_at(event.time_s, FlightEvent(kind, f"{event.code.value}: {event.text}"))
        elif isinstance(event, UserAction):
            self._on_action(event)

    def _on_action(self, action: UserAction) -> None:
        if action.code is ActionCode.TAKEOFF:
            self.begin()
        logged = _ACTION_EVENTS.get(action.code)
        if logged is not None:
            self.record(logged)
        elif action.code is not ActionCode.RESET:
            kind = _ACTION_KINDS.get(action.code, EventKind.INFO)
            self.record_at(action.time_s, FlightEvent(kind, f"{action.code.value}: {action.text}"))

    def collector(self, params: CollectorParams | None = None) -> LoggedCollector:
        """A dataset collector in the data folder whose samples go into the log."""
        return LoggedCollector(self.data_dir, params, on_sample=self.record_sample)

    @property
    def recorder(self) -> LogRecorder | None:
        """The open flight's recorder (None between flights)."""
        return self._recorder

    @property
    def path(self) -> Path | None:
        """The open flight's log (None between flights)."""
        return None if self._recorder is None else self._recorder.flight_log.path

    # --- flights --------------------------------------------------------------------

    def open(self, now_s: float) -> None:
        """Start a new flight's log now (done by itself on take-off)."""
        self.close()
        try:
            path = flight_log_path(self.data_dir, self._wall_clock(), self._name)
            started = self._wall_clock().isoformat()
            flight_log = FlightLog(path, metadata={"started_utc": started, **self.metadata})
        except (FlightLogError, ValueError) as exc:
            self._fail(f"cannot start a flight log: {exc}")
            return
        self._recorder = LogRecorder(flight_log)
        self._flew = False
        self._last_command = None
        self.paths.append(path)
        for mark in self.marks:
            try:
                flight_log.log_target(now_s, mark)
            except (FlightLogError, ValueError) as exc:
                self._fail(f"cannot log the target {mark.name}: {exc}")
        if self._mode is not None:
            self._recorder.record_mode(now_s, self._mode)
        log.info("flight log %s", path)

    def close(self) -> None:
        """Finish the open flight's log, if any (safe to call twice)."""
        recorder, self._recorder = self._recorder, None
        if recorder is not None:
            recorder.close()
            if recorder.failure is not None:
                self._fail(recorder.failure)
            for callback in self.on_close:
                callback(recorder.flight_log.path)

    async def run(self, drone: Drone) -> None:
        """Follow the drone's telemetry and camera until its link ends (cancel to stop)."""
        tasks = [
            asyncio.create_task(self._telemetry(drone.telemetry())),
            asyncio.create_task(self._frames(drone.frames())),
        ]
        try:
            await asyncio.gather(*tasks)
        except LinkLost:
            pass  # the link is gone: the flight is over
        finally:
            for task in tasks:
                task.cancel()
            self.close()

    async def _telemetry(self, samples: AsyncIterator[Telemetry]) -> None:
        async for telemetry in samples:
            self.on_telemetry(telemetry)

    async def _frames(self, frames: AsyncIterator[Frame]) -> None:
        async for frame in frames:
            self.on_frame(frame)

    def on_telemetry(self, telemetry: Telemetry) -> None:
        now_s = self._clock.now_s()
        state = telemetry.state
        if self._recorder is None and state.airborne:
            self.open(now_s)
        recorder = self._recorder
        if recorder is None:
            return
        recorder.record_telemetry(now_s, telemetry)
        self._flew = self._flew or state.airborne
        if state is DroneState.LANDED and self._flew:
            recorder.record(now_s, FlightEvent(EventKind.LAND, "landed"))
            self.close()

    def begin(self) -> None:
        """A take-off was asked for: start a log now unless one is open."""
        if self._recorder is None:
            self.open(self._clock.now_s())

    def on_frame(self, frame: Frame) -> None:
        recorder = self._recorder
        if recorder is None:
            return
        now_s = self._clock.now_s()
        recorder.record_frame(now_s, frame)
        truth = frame.truth
        if truth is not None:
            recorder.record_truth(frame.time_s if frame.time_s >= 0 else now_s, truth)

    def on_command(self, command: Command, source: CommandSource) -> None:
        """Log a command sent to the drone: each change, and a repeat at least every
        `COMMAND_REPEAT_S` (the loop sends 100 a second; most are the same)."""
        recorder = self._recorder
        if recorder is None:
            return
        now_s = self._clock.now_s()
        last = self._last_command
        if (
            last is not None
            and last[1:] == (command, source)
            and now_s - last[0] < COMMAND_REPEAT_S
        ):
            return
        self._last_command = (now_s, command, source)
        recorder.record_command(now_s, command, source)

    # --- what the collector and a study tell the log --------------------

    def record_at(self, time_s: float, event: FlightEvent) -> None:
        """Log `event` at `time_s` (a study's "target reached", say)."""
        if self._recorder is not None:
            self._recorder.record(time_s, event)

    def record(self, event: FlightEvent) -> None:
        if self._recorder is not None:
            self._recorder.record(self._clock.now_s(), event)

    def record_sample(self, sample: DatasetSample) -> None:
        if self._recorder is not None:
            self._recorder.record_sample(self._clock.now_s(), sample)

    def _fail(self, text: str) -> None:
        if self.failure is None:
            self.failure = text
            log.error("%s", text)


class LoggedCollector(DatasetCollector):
    """A `DatasetCollector` that hands every sample it writes to `on_sample`."""

    def __init__(
        self,
        data_dir: Path,
        params: CollectorParams | None = None,
        *,
        on_sample: Callable[[DatasetSample], None],
    ) -> None:
        super().__init__(data_dir, params)
        self._on_sample = on_sample

    def save(
        self, frame: Frame, box_px: BoxPx, result: TrackResult, **context: Unpack[SampleContext]
    ) -> DatasetSample:
        sample = super().save(frame, box_px, result, **context)
        self._on_sample(sample)
        return sample
