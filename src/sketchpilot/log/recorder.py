"""`LogRecorder`: the flight's view of its log, cheap and never raising.

`FlightLogger` hands it what it hears: tracking results, modes, events, commands,
telemetry, ground truth, frames and dataset samples. A log that fails to write (a full
disk) must not stop a flight, so every call here logs the first failure and then drops
records quietly; `failure` says what went wrong.
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable
from typing import ParamSpec

from sketchpilot.command import Command
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import DroneState, Frame, Telemetry
from sketchpilot.errors import FlightLogError
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.vision.tracker import TrackResult

from .mcap import FlightLog
from .messages import CommandSource, EventKind, FlightEvent

log = logging.getLogger(__name__)
P = ParamSpec("P")


class LogRecorder:
    """Records a flight into a `FlightLog`; the calls never raise (see the module)."""

    def __init__(self, flight_log: FlightLog) -> None:
        self.flight_log = flight_log
        self._mode: str | None = None
        self._state: DroneState | None = None
        self.failure: str | None = None

    def _try(
        self, what: str, write: Callable[P, object], *args: P.args, **kwargs: P.kwargs
    ) -> None:
        try:
            write(*args, **kwargs)
        except (FlightLogError, ValueError) as exc:
            if self.failure is None:
                self.failure = f"flight log stopped recording ({what}): {exc}"
                log.error("%s", self.failure)

    def record_mode(self, now_s: float, mode: enum.Enum | str) -> None:
        """Log a MODE event when the mode differs from the last one (call it freely)."""
        name = mode.value if isinstance(mode, enum.Enum) else mode
        if name == self._mode:
            return
        self._mode = str(name)
        self.record(now_s, FlightEvent(EventKind.MODE, f"mode {name}", mode=str(name)))

    def record_track(self, frame: Frame, result: TrackResult, mode: enum.Enum) -> None:
        self._try("track", self.flight_log.log_track, frame.time_s, frame.frame_id, result)
        self.record_mode(frame.time_s, mode)

    def record(self, now_s: float, event: FlightEvent) -> None:
        self._try("event", self.flight_log.log_event, now_s, event)

    def record_command(self, now_s: float, command: Command, source: CommandSource) -> None:
        self._try("command", self.flight_log.log_command, now_s, command, source)

    def record_telemetry(self, now_s: float, telemetry: Telemetry) -> None:
        """Log telemetry, and a CRASH event when the drone enters the crashed state."""
        self._try("telemetry", self.flight_log.log_telemetry, now_s, telemetry)
        if telemetry.state is DroneState.CRASHED and self._state is not DroneState.CRASHED:
            self.record(now_s, FlightEvent(EventKind.CRASH, "the drone crashed"))
        self._state = telemetry.state

    def record_frame(self, now_s: float, frame: Frame) -> None:
        """Offer a camera frame: a thumbnail is kept about twice a second."""
        self._try("thumbnail", self.flight_log.log_thumbnail, now_s, frame)

    def record_truth(self, now_s: float, truth: GroundTruth) -> None:
        self._try("ground truth", self.flight_log.log_truth, now_s, truth)

    def record_sample(self, now_s: float, sample: DatasetSample) -> None:
        self._try("dataset sample", self.flight_log.log_sample, now_s, sample)

    def close(self) -> None:
        """Finish the log (the summary and footer); never raises."""
        self._try("close", self.flight_log.close)
