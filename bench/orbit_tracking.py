"""How far round an orbit each tracker stays on the ball: the limit of ORBIT mode.

The simulator flies an orbit round the ball with the ground-truth box as its "tracker"
(so that the flight itself is perfect), and records every camera frame with the ball's
true box. Each tracker then runs over that recording, started on the true box at the
orbit's start, and its box is compared with the true one frame by frame:

- IoU at 30, 60, 90, 135 and 180 degrees round the ball;
- the angle at which the IoU first falls under 0.3 (the drone would then be circling
  something else);
- the share of frames the tracker still believed it was on target after that.

Circling a textured ball turns its texture in view, which a correlation filter follows,
so its box slides off the ball's silhouette; this measures how soon (the paper's MOSSE
within degrees; the filter tracker, held on the ball's colour silhouette, not at all
over a whole turn).

    python bench/orbit_tracking.py [--degrees D] [--speed DEG_S]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import time

import numpy as np
import numpy.typing as npt

from sketchpilot.control.autopilot import OrbitPlan
from sketchpilot.control.collect import approach, find_target
from sketchpilot.control.headless import SimFlight
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.factory import TRACKER_KINDS, make_tracker

BALL_XY_M = (2.5, 0.6)


async def record(
    degrees: float, speed_deg_s: float
) -> tuple[list[npt.NDArray[np.uint8]], list[BoxPx], list[float]]:
    """Frames, true boxes and the drone's angle travelled round the ball (degrees)."""
    frames: list[npt.NDArray[np.uint8]] = []
    boxes: list[BoxPx] = []
    angles: list[float] = []
    async with SimFlight(tracker="truth") as sim:
        await sim.takeoff()
        await find_target(sim, "ball")
        sim.select("ball")
        await sim.wait(1.0)
        await approach(sim, "ball", 1.0)
        sim.flight.start_orbit(OrbitPlan(speed_deg_s, angle_deg=degrees, frame=False), sim.now_s())
        last_id = -1
        start_azimuth = None
        travelled = 0.0
        previous = 0.0
        while sim.flight.mode_state.mode.name == "ORBIT":
            await sim.wait(1 / 60)
            frame, truth = sim.drone.last_frame, sim.drone.last_truth
            if frame is None or truth is None or frame.frame_id == last_id:
                continue
            last_id = frame.frame_id
            ball = truth.object("ball")
            if ball.box_px is None or truth.frame_id != frame.frame_id:
                continue
            azimuth = math.atan2(truth.pose.y_m - BALL_XY_M[1], truth.pose.x_m - BALL_XY_M[0])
            if start_azimuth is None:
                start_azimuth = previous = azimuth
            travelled += (azimuth - previous + math.pi) % (2 * math.pi) - math.pi
            previous = azimuth
            frames.append(frame.image)
            boxes.append(ball.box_px)
            angles.append(abs(math.degrees(travelled)))
    return frames, boxes, angles


def evaluate(
    kind: str, frames: list[npt.NDArray[np.uint8]], boxes: list[BoxPx], angles: list[float]
) -> None:
    tracker = make_tracker(kind, np.random.default_rng(0))
    tracker.init(frames[0], boxes[0])
    ious, oks = [1.0], [True]
    start = time.perf_counter()
    for image, truth in zip(frames[1:], boxes[1:], strict=True):
        result = tracker.update(image)
        ious.append(result.box_px.iou(truth))
        oks.append(result.ok)
    ms = 1000 * (time.perf_counter() - start) / max(1, len(frames) - 1)
    marks = []
    for mark in (30, 60, 90, 135, 180):
        index = next((i for i, a in enumerate(angles) if a >= mark), None)
        marks.append("   n/a" if index is None else f"{ious[index]:6.2f}")
    off = next((i for i, iou in enumerate(ious) if iou < 0.3), None)
    off_text = "never" if off is None else f"{angles[off]:5.0f} deg"
    believed = float(np.mean(oks[off:])) if off is not None else float("nan")
    print(
        f"  {kind:<8} {'':<6}{''.join(f' {m}' for m in marks)}   off the ball at {off_text}"
        f"   'ok' after that {believed:6.1%}   {ms:5.1f} ms/frame"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--degrees", type=float, default=200.0, help="orbit length")
    parser.add_argument("--speed", type=float, default=16.0, help="orbit speed, deg/s")
    args = parser.parse_args()
    frames, boxes, angles = asyncio.run(record(args.degrees, args.speed))
    print(
        f"orbit round the ball at 1 m, {args.speed:g} deg/s: {len(frames)} frames over "
        f"{angles[-1]:.0f} degrees"
    )
    print(f"  {'tracker':<8} {'IoU at':<6}" + "".join(f"{a:>7}" for a in (30, 60, 90, 135, 180)))
    # ("default" is the learned tracker under its other name)
    for kind in (k for k in TRACKER_KINDS if k != "default"):
        evaluate(kind, frames, boxes, angles)


if __name__ == "__main__":
    main()
