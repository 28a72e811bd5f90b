from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from log_fakes import CLIMB_S, DURATION_S, PATH_LENGTH_M, SIDE_S, write_synthetic_flight
from matplotlib.image import imread

from sketchpilot.errors import FlightLogError
from sketchpilot.log.mcap import FlightLog
from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.report import (
    FLIGHT_PATH_SIZE_PX,
    TIMELINE_SIZE_PX,
    flight_metrics,
    write_report,
)


def assert_png(path: Path, size_px: tuple[int, int]) -> None:
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(path)
    assert image.shape[1::-1] == size_px
    # Not blank: a real drawing has many distinct colours.
    assert len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 20


def test_report_of_a_synthetic_flight_has_both_figures_and_matching_metrics(
    tmp_path: Path,
) -> None:
    log = tmp_path / "flight.mcap"
    write_synthetic_flight(log)
    metrics = write_report(read_flight_log(log), tmp_path / "report")
    assert_png(tmp_path / "report" / "flight_path.png", FLIGHT_PATH_SIZE_PX)
    assert_png(tmp_path / "report" / "timeline.png", TIMELINE_SIZE_PX)
    saved = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert saved == metrics.to_json()
    assert saved["distance_m"] == pytest.approx(PATH_LENGTH_M, rel=0.05)
    assert saved["path_source"] == "ground truth"
    assert saved["duration_s"] == pytest.approx(DURATION_S, abs=0.05)
    assert saved["crashes"] == 1 and saved["crash_times_s"] == [pytest.approx(DURATION_S)]
    assert saved["targets_total"] == 2 and saved["targets_reached"] == 1
    assert saved["targets"] == [
        {"name": "alarm", "reached_s": pytest.approx(CLIMB_S + SIDE_S, abs=0.05)},
        {"name": "ball", "reached_s": None},
    ]
    assert saved["images"] == 8 and saved["mean_psr"] == 25.0
    # The samples were taken from 4 s to 11 s along the square around the ball.
    assert 0.1 < saved["coverage"] < 0.5
    assert saved["log_complete"] is True


def test_without_ground_truth_the_path_is_dead_reckoned_from_telemetry(tmp_path: Path) -> None:
    log = tmp_path / "flight.mcap"
    write_synthetic_flight(log, with_truth=False)
    metrics = flight_metrics(read_flight_log(log))
    assert metrics.path_source == "telemetry"
    assert metrics.distance_m == pytest.approx(PATH_LENGTH_M, rel=0.05)
    # No ground truth: coverage comes from the samples' headings, and they have none.
    assert metrics.coverage == 0.0


def test_a_crash_seen_only_in_telemetry_is_counted_once(tmp_path: Path) -> None:
    from sketchpilot.drone.api import DroneState, Telemetry
    from sketchpilot.log.messages import EventKind, FlightEvent

    log = tmp_path / "f.mcap"
    with FlightLog(log) as flight:
        states = [DroneState.FLYING] * 5 + [DroneState.CRASHED] * 3 + [DroneState.LANDED]
        states += [DroneState.FLYING] * 3 + [DroneState.CRASHED] * 2
        for i, state in enumerate(states):
            flight.log_telemetry(i * 1.0, Telemetry(i * 1.0, state, 50.0, 0.0))
        flight.log_event(12.2, FlightEvent(EventKind.CRASH, "hit the cabinet"))
    metrics = flight_metrics(read_flight_log(log))
    assert metrics.crashes == 2
    assert metrics.crash_times_s == (5.0, 12.2)


def test_an_empty_log_has_nothing_to_report(tmp_path: Path) -> None:
    log = tmp_path / "empty.mcap"
    FlightLog(log).close()
    with pytest.raises(FlightLogError, match="no messages"):
        write_report(read_flight_log(log), tmp_path / "out")


def test_a_reset_jump_back_to_the_start_is_not_distance_flown(tmp_path: Path) -> None:
    from sketchpilot.geometry import Pose
    from sketchpilot.sim.truth import GroundTruth

    log = tmp_path / "f.mcap"
    with FlightLog(log) as flight:
        for i in range(31):  # 3 m east at 1 m/s
            flight.log_truth(i / 10, GroundTruth(i, i / 10, Pose(i / 10, 0.0, 1.0, 0.0), ()))
        for i in range(31, 41):  # reset to the start, then hover there
            flight.log_truth(i / 10, GroundTruth(i, i / 10, Pose(0.0, 0.0, 1.0, 0.0), ()))
    assert flight_metrics(read_flight_log(log)).distance_m == pytest.approx(3.0)
