"""A short flight of the real simulator, logged and reported."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from sketchpilot.command import Command
from sketchpilot.dataset.store import CollectionWriter
from sketchpilot.drone.api import Frame
from sketchpilot.geometry import Pose
from sketchpilot.log.mcap import FlightLog
from sketchpilot.log.messages import CommandSource, EventKind, FlightEvent, TargetMark
from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.report import flight_metrics, write_report
from sketchpilot.sim.config import CameraParams, SimConfig
from sketchpilot.sim.engine import SimWorld
from sketchpilot.vision.tracker import TrackResult

CONTROL_DT_S = 0.01
# A clear lane across the default room, facing east.
START = Pose(-3.4, 1.5, 1.2, 0.0)
PLAN = [  # (command, seconds)
    (Command(pitch=0.5), 2.0),
    (Command(yaw_rate=0.6), 1.0),
    (Command(roll=-0.4, vz=0.3), 1.5),
    (Command.hover(), 0.5),
]


def fly_logged(tmp_path: Path, *, render: bool) -> tuple[Path, float]:
    """Fly PLAN in the simulator, logging it; returns the log and the true path length."""
    camera = dataclasses.replace(CameraParams.load(), width_px=160, height_px=90, fps=10.0)
    world = SimWorld(SimConfig(start_pose=START, camera=camera, render=render))
    path = tmp_path / ("rendered.mcap" if render else "physics.mcap")
    length = 0.0
    last = world.pose
    try:
        with FlightLog(path, metadata={"drone": "sim"}) as flight:
            flight.log_target(0.0, TargetMark("far wall", 3.0, 1.5, 1.2))
            flight.log_event(0.0, FlightEvent(EventKind.MODE, "manual", mode="manual"))
            collection = CollectionWriter(tmp_path, "sim") if render else None
            for command, duration_s in PLAN:
                end = world.time_s + duration_s
                while world.time_s < end - 1e-9:
                    world.send(command)
                    frames = world.advance_to(world.time_s + CONTROL_DT_S)
                    t = world.time_s
                    flight.log_command(t, command, CommandSource.PILOT)
                    flight.log_telemetry(t, world.telemetry())
                    pose = world.pose
                    length += math.dist(
                        (pose.x_m, pose.y_m, pose.z_m), (last.x_m, last.y_m, last.z_m)
                    )
                    last = pose
                    if not render:
                        continue
                    for frame in frames:
                        flight.log_truth(frame.time_s, frame.truth)
                        camera_frame = Frame(frame.frame_id, frame.time_s, frame.image)
                        flight.log_thumbnail(frame.time_s, camera_frame)
                        visible = [o for o in frame.truth.objects if o.visible and o.box_px]
                        if not visible:
                            continue
                        target = visible[0]
                        assert target.box_px is not None
                        box = target.box_px
                        result = TrackResult(box, 30.0, True, (box.cx, box.cy))
                        flight.log_track(frame.time_s, frame.frame_id, result)
                        if collection is not None and frame.frame_id % 5 == 0:
                            sample = collection.add(
                                frame.image, box_px=target.box_px, psr=30.0,
                                capture_time_s=frame.time_s, frame_id=frame.frame_id,
                                label=target.label, truth_pose=frame.truth.pose,
                                target_bearing_rad=target.bearing_rad,
                            )  # fmt: skip
                            flight.log_sample(frame.time_s, sample)
            if collection is not None:
                collection.close()
            flight.log_event(world.time_s, FlightEvent(EventKind.LAND, "land"))
    finally:
        world.close()
    return path, length


@pytest.mark.slow
def test_a_simulated_flight_logs_every_channel_and_its_report_matches_the_truth(
    tmp_path: Path,
) -> None:
    log, true_length_m = fly_logged(tmp_path, render=True)
    record = read_flight_log(log)
    assert record.complete
    for name in ("commands", "telemetry", "tracks", "events", "samples", "truths", "targets",
                 "thumbnails"):  # fmt: skip
        assert getattr(record, name), f"no {name} in the log"
    assert len(record.commands) == 500
    metrics = write_report(record, tmp_path / "report")
    assert metrics.path_source == "ground truth"
    assert metrics.distance_m == pytest.approx(true_length_m, rel=0.05)
    assert true_length_m > 1.5
    assert metrics.duration_s == pytest.approx(5.0, abs=0.05)
    assert metrics.crashes == 0 and metrics.images == len(record.samples)
    for png in ("flight_path.png", "timeline.png"):
        assert (tmp_path / "report" / png).stat().st_size > 10_000


@pytest.mark.slow
def test_dead_reckoning_from_simulated_telemetry_follows_the_true_path(tmp_path: Path) -> None:
    log, true_length_m = fly_logged(tmp_path, render=False)
    metrics = flight_metrics(read_flight_log(log))
    assert metrics.path_source == "telemetry"
    assert metrics.distance_m == pytest.approx(true_length_m, rel=0.05)
