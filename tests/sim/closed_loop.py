"""Shared steps of the closed-loop scenarios: the real simulator, the real tracker."""

from __future__ import annotations

import math

from sketchpilot.control.headless import SimFlight, TracePoint

W, H = 640, 360


def errors(point: TracePoint) -> tuple[float, float]:
    """The ball's true centroid error (x, y) in that frame, from ground truth."""
    box = point.target_box_px
    if box is None:
        return math.inf, math.inf
    return (box.cx - W / 2) / W, (box.cy - H / 2) / H


def since(sim: SimFlight, start_s: float) -> list[TracePoint]:
    return [p for p in sim.trace if p.time_s >= start_s]


def azimuth_travelled_deg(points: list[TracePoint], centre: tuple[float, float]) -> float:
    """How far round `centre` the drone went, signed (counter-clockwise positive)."""
    total = 0.0
    last = None
    for p in points:
        azimuth = math.atan2(p.y_m - centre[1], p.x_m - centre[0])
        if last is not None:
            total += (azimuth - last + math.pi) % (2 * math.pi) - math.pi
        last = azimuth
    return math.degrees(total)
