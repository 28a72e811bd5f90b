"""Synthetic frames, tracker results and collections for the dataset tests."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sketchpilot.dataset.store import CollectionWriter
from sketchpilot.drone.api import DroneState, Frame, Telemetry
from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.vision.tracker import TrackResult

WIDTH_PX, HEIGHT_PX = 160, 120


def make_frame(frame_id: int, time_s: float, seed: int = 0) -> Frame:
    rng = np.random.default_rng(seed + frame_id)
    image = rng.integers(0, 256, size=(HEIGHT_PX, WIDTH_PX, 3), dtype=np.uint8)
    return Frame(frame_id=frame_id, time_s=time_s, image=image)


def track(psr: float = 20.0, ok: bool = True, box: BoxPx | None = None) -> TrackResult:
    box = box or BoxPx(40, 30, 50, 40)
    return TrackResult(box_px=box, psr=psr, ok=ok, peak_px=(box.cx, box.cy))


def telemetry(time_s: float, yaw_rad: float = 0.0) -> Telemetry:
    return Telemetry(
        time_s=time_s, state=DroneState.FLYING, battery_pct=80.0, altitude_m=1.2, yaw_rad=yaw_rad
    )


def fill_collection(
    root: Path, name: str, count: int, label: Callable[[int], str] = lambda i: "ball"
) -> None:
    """Write `count` samples around a full circle of views (drone at azimuth 2 pi i / n)."""
    with CollectionWriter(root, name) as writer:
        for i in range(count):
            azimuth = 2 * math.pi * i / count
            frame = make_frame(i, 0.5 * i)
            writer.add(
                frame.image,
                box_px=BoxPx(10 + i % 7, 20, 60, 50),
                psr=10.0 + i,
                capture_time_s=frame.time_s,
                frame_id=frame.frame_id,
                label=label(i),
                telemetry=telemetry(frame.time_s, yaw_rad=azimuth + math.pi),
                truth_pose=Pose(math.cos(azimuth), math.sin(azimuth), 1.2, azimuth + math.pi),
                target_bearing_rad=azimuth + math.pi,
            )
