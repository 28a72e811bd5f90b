"""A synthetic flight written to a flight log: a climb then a 2 m square at 1 m."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sketchpilot.command import Command
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import DroneState, Frame, Telemetry
from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.log.mcap import FlightLog
from sketchpilot.log.messages import CommandSource, EventKind, FlightEvent, TargetMark
from sketchpilot.sim.truth import GroundTruth, ObjectTruth
from sketchpilot.vision.tracker import TrackResult

SQUARE_M = 2.0
ALTITUDE_M = 1.0
SPEED_M_S = 0.5
CLIMB_S = ALTITUDE_M / SPEED_M_S
SIDE_S = SQUARE_M / SPEED_M_S
DURATION_S = CLIMB_S + 4 * SIDE_S  # 2 s climb + 16 s square
PATH_LENGTH_M = ALTITUDE_M + 4 * SQUARE_M
CORNERS = [(0.0, 0.0), (SQUARE_M, 0.0), (SQUARE_M, SQUARE_M), (0.0, SQUARE_M), (0.0, 0.0)]
RATE_HZ = 30


def state_at(t: float) -> tuple[Pose, tuple[float, float, float]]:
    """The pose and the world velocity at time t (yaw follows the direction of travel)."""
    if t < CLIMB_S:
        return Pose(0.0, 0.0, SPEED_M_S * t, 0.0), (0.0, 0.0, SPEED_M_S)
    side = min(int((t - CLIMB_S) // SIDE_S), 3)
    f = min((t - CLIMB_S - side * SIDE_S) / SIDE_S, 1.0)
    (x0, y0), (x1, y1) = CORNERS[side], CORNERS[side + 1]
    yaw = math.atan2(y1 - y0, x1 - x0)
    velocity = (SPEED_M_S * math.cos(yaw), SPEED_M_S * math.sin(yaw), 0.0)
    return Pose(x0 + f * (x1 - x0), y0 + f * (y1 - y0), ALTITUDE_M, yaw), velocity


def write_synthetic_flight(path: Path, *, with_truth: bool = True) -> None:
    ball = (1.0, 1.0, 0.5)
    frame_image = np.full((360, 640, 3), 90, np.uint8)
    with FlightLog(path, metadata={"drone": "sim", "pilot": "test"}) as log:
        log.log_target(0.0, TargetMark("alarm", SQUARE_M, 0.0, 1.5))
        log.log_target(0.0, TargetMark("ball", *ball))
        log.log_event(0.0, FlightEvent(EventKind.PILOT, "alice pilots", pilot="alice"))
        log.log_event(0.0, FlightEvent(EventKind.TAKEOFF, "take off"))
        log.log_event(0.0, FlightEvent(EventKind.MODE, "manual", mode="manual"))
        index = 0
        n = round(DURATION_S * RATE_HZ)
        for i in range(n + 1):
            t = i / RATE_HZ
            pose, (vx, vy, vz) = state_at(t)
            c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
            body = (c * vx + s * vy, -s * vx + c * vy)
            log.log_telemetry(
                t,
                Telemetry(
                    t,
                    DroneState.FLYING,
                    90.0 - t,
                    pose.z_m,
                    yaw_rad=pose.yaw_rad,
                    vx_m_s=body[0],
                    vy_m_s=body[1],
                    vz_m_s=vz,
                ),
            )
            bearing = math.atan2(ball[1] - pose.y_m, ball[0] - pose.x_m)
            if with_truth:
                obj = ObjectTruth("ball", "ball", None, True, ball, 1.0, bearing)
                log.log_truth(t, GroundTruth(i, t, pose, (obj,)))
            for k in range(3):
                log.log_command(t + k / 100, Command(pitch=0.4), CommandSource.PILOT)
            box = BoxPx(300, 160, 40, 40)
            psr = 25.0 if t < 12 else 5.0
            log.log_track(t, i, TrackResult(box, psr, psr > 8, (box.cx, box.cy)))
            log.log_thumbnail(t, Frame(i, t, frame_image))
            if i % RATE_HZ == 0 and 4 <= t < 12:
                index += 1
                sample = DatasetSample(
                    index,
                    640,
                    360,
                    box,
                    psr,
                    t,
                    i,
                    "ball",
                    truth_pose=pose if with_truth else None,
                    target_bearing_rad=bearing if with_truth else None,
                )
                log.log_sample(t, sample)
            if i == 4 * RATE_HZ:
                log.log_event(t, FlightEvent(EventKind.MODE, "tracking", mode="tracking"))
            if i == round((CLIMB_S + SIDE_S) * RATE_HZ):
                log.log_event(t, FlightEvent(EventKind.TARGET_REACHED, "alarm", target="alarm"))
            if i == 12 * RATE_HZ:
                log.log_event(t, FlightEvent(EventKind.WARNING, "target lost"))
                log.log_event(t, FlightEvent(EventKind.MODE, "lost", mode="lost"))
        log.log_event(DURATION_S, FlightEvent(EventKind.CRASH, "hit the wall"))
