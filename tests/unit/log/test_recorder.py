from __future__ import annotations

from pathlib import Path

import numpy as np

from sketchpilot.command import Command
from sketchpilot.control.modes import Mode
from sketchpilot.drone.api import DroneState, Frame, Telemetry
from sketchpilot.geometry import BoxPx
from sketchpilot.log.mcap import FlightLog
from sketchpilot.log.messages import CommandSource, EventKind, FlightEvent
from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.recorder import LogRecorder
from sketchpilot.vision.tracker import TrackResult


def test_the_recorder_logs_a_flight_as_the_logger_hands_it_over(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    recorder = LogRecorder(FlightLog(path))
    image = np.zeros((90, 160, 3), np.uint8)
    result = TrackResult(BoxPx(10, 10, 20, 20), 30.0, True, (20.0, 20.0))
    for i in range(10):
        t = i / 10
        frame = Frame(i, t, image)
        recorder.record_track(frame, result, Mode.TRACKING if i < 5 else Mode.LOST)
        recorder.record_frame(t, frame)
        recorder.record_command(t, Command(yaw_rate=0.2), CommandSource.AUTOPILOT)
        state = DroneState.CRASHED if i >= 8 else DroneState.FLYING
        recorder.record_telemetry(t, Telemetry(t, state, 70.0, 1.0))
    recorder.record(0.3, FlightEvent(EventKind.WARNING, "Too close to the target: backing off."))
    recorder.close()
    record = read_flight_log(path)
    assert len(record.tracks) == 10 and len(record.commands) == 10
    assert len(record.thumbnails) == 2
    modes = [e.value.mode for e in record.events if e.value.kind is EventKind.MODE]
    assert modes == ["tracking", "lost"]
    kinds = [e.value.kind for e in record.events]
    assert kinds.count(EventKind.CRASH) == 1 and kinds.count(EventKind.WARNING) == 1
    assert recorder.failure is None


def test_the_recorder_never_raises_when_its_log_fails(tmp_path: Path) -> None:
    flight_log = FlightLog(tmp_path / "f.mcap")
    recorder = LogRecorder(flight_log)
    flight_log.close()
    recorder.record_command(1.0, Command(), CommandSource.SAFETY)
    recorder.record_command(-1.0, Command(), CommandSource.SAFETY)
    recorder.close()
    assert recorder.failure is not None and "closed" in recorder.failure
