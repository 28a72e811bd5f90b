"""`FlightLogger`: a flight log for every flight of a running drone.

`sketchpilot serve` and `sketchpilot study run` compose it beside the control loop:

- `wrap(drone)` gives the drone the control loop sends through: commands are logged
  with their source (pilot, autopilot or safety, from the arbiter and the flight's
  mode), each change at once and an unchanged one every 0.1 s; take-off, landing and
  emergency requests are logged as events.
- `run(drone)` follows the telemetry and the camera: a new MCAP file is opened in
  ``DATA/logs/`` when the drone leaves the ground and closed once it has landed again
  (or been reset after a crash), so each flight gets its own log. Frames give the
  thumbnails and, on the simulator, the ground truth.
- It is the flight's recorder (`Flight(recorder=...)`: tracking results, mode changes,
  warnings) and, through `LoggedCollector`, the sink of the dataset samples.
- `marks` (a study's targets, say) are written into every log it opens; `record_event`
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
from typing import Protocol, Unpack

from sketchpilot.clock import Clock
from sketchpilot.command import AXES, Command
from sketchpilot.control.arbiter import ALL_AXES, Arbiter
from sketchpilot.control.modes import Mode
from sketchpilot.dataset.collector import CollectorParams, DatasetCollector, SampleContext
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import Drone, DroneState, DroneWrapper, Frame, Telemetry
from sketchpilot.errors import FlightLogError, LinkLost
from sketchpilot.geometry import BoxPx
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.vision.tracker import TrackResult

from .mcap import FlightLog, flight_log_path
from .messages import CommandSource, EventKind, FlightEvent, TargetMark
from .recorder import LogRecorder

log = logging.getLogger(__name__)

# An unchanged command is logged again after this long (changes are logged at once).
COMMAND_REPEAT_S = 0.1


class FlightModes(Protocol):
    """What the logger reads of the flight to tell autopilot commands from the pilot's."""

    @property
    def mode(self) -> Mode: ...

    def pilot_axes(self) -> frozenset[str]: ...


def utc_now() -> datetime:
    """The wall-clock time, for log file names (pass another callable in tests)."""
    return datetime.now(UTC)


class FlightLogger:
    """One log per flight (see the module docstring).

    data_dir: the data folder (logs go to ``data_dir/logs``). clock: the flight's clock.
    name: the log names' suffix (letters, digits, '.', '_', '-'). metadata: stored in
    every log. truth_for: the simulator's ground truth of a frame id (None on a real
    drone). wall_clock: the wall-clock start of each log, for its file name.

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
        truth_for: Callable[[int], GroundTruth | None] | None = None,
        wall_clock: Callable[[], datetime] = utc_now,
    ) -> None:
        flight_log_path(Path(data_dir), datetime(2000, 1, 1, tzinfo=UTC), name)  # checks name
        self.data_dir = Path(data_dir)
        self._clock = clock
        self._name = name
        self.metadata = dict(metadata or {})
        self._truth_for = truth_for
        self._wall_clock = wall_clock
        self.marks: list[TargetMark] = []
        self.paths: list[Path] = []
        # Called with each log's path once it is closed (complete, or cut by a failure).
        self.on_close: list[Callable[[Path], None]] = []
        self.failure: str | None = None
        self._recorder: LogRecorder | None = None
        self._arbiter: Arbiter | None = None
        self._flight: FlightModes | None = None
        self._flew = False  # the open log's drone has left the ground
        self._last_command: tuple[float, Command, CommandSource] | None = None

    # --- composition ----------------------------------------------------------------

    def wrap(self, drone: Drone) -> LoggedDrone:
        """The drone to give the control loop: its commands and requests are logged."""
        return LoggedDrone(drone, self)

    def attach(self, arbiter: Arbiter, flight: FlightModes | None) -> None:
        """Where command sources come from: the arbiter and the flight's mode."""
        self._arbiter = arbiter
        self._flight = flight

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
        if self._flight is not None:
            self._recorder.record_mode(now_s, self._flight.mode)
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
        truth = self._truth_for(frame.frame_id) if self._truth_for is not None else None
        if truth is not None:
            recorder.record_truth(frame.time_s if frame.time_s >= 0 else now_s, truth)

    def on_command(self, command: Command) -> None:
        """Log a command sent to the drone: each change, and a repeat at least every
        `COMMAND_REPEAT_S` (the loop sends 100 a second; most are the same)."""
        recorder = self._recorder
        if recorder is None:
            return
        now_s = self._clock.now_s()
        source = self._source(command, now_s)
        last = self._last_command
        if (
            last is not None
            and last[1:] == (command, source)
            and now_s - last[0] < COMMAND_REPEAT_S
        ):
            return
        self._last_command = (now_s, command, source)
        recorder.record_command(now_s, command, source)

    def _source(self, command: Command, now_s: float) -> CommandSource:
        arbiter, flight = self._arbiter, self._flight
        if arbiter is None:
            return CommandSource.PILOT
        if arbiter.stopped and command.is_hover:
            return CommandSource.SAFETY
        pilot_axes = flight.pilot_axes() if flight is not None else ALL_AXES
        held = arbiter.pilot_command(now_s).as_tuple()
        if any(v is not None and a in pilot_axes for a, v in zip(AXES, held, strict=True)):
            return CommandSource.PILOT
        if flight is not None and flight.mode in (Mode.TRACKING, Mode.ORBIT):
            return CommandSource.AUTOPILOT
        return CommandSource.SAFETY  # hover: nobody commands, or a stroke lapsed

    # --- what the flight, the collector and a study tell the log --------------------

    def record_track(self, frame: Frame, result: TrackResult, mode: enum.Enum) -> None:
        if self._recorder is not None:
            self._recorder.record_track(frame, result, mode)

    def record_event(self, time_s: float, code: str, text: str) -> None:
        if self._recorder is not None:
            self._recorder.record_event(time_s, code, text)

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


class LoggedDrone(DroneWrapper):
    """A drone whose commands and requests are logged by a `FlightLogger`."""

    def __init__(self, drone: Drone, logger: FlightLogger) -> None:
        super().__init__(drone)
        self._logger = logger

    async def takeoff(self) -> None:
        await self.inner.takeoff()
        self._logger.begin()
        self._logger.record(FlightEvent(EventKind.TAKEOFF, "take-off requested"))

    async def land(self) -> None:
        await self.inner.land()
        self._logger.record(FlightEvent(EventKind.LAND, "landing requested"))

    async def emergency(self) -> None:
        await self.inner.emergency()
        self._logger.record(FlightEvent(EventKind.WARNING, "emergency: motors cut"))

    def send(self, command: Command) -> None:
        self.inner.send(command)
        self._logger.on_command(command)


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
