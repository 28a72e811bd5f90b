"""`FlightParams`: the flight's timeouts, its smallest target and its thread hop."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sketchpilot.control.autopilot import AutopilotParams


@dataclass(frozen=True, slots=True)
class FlightParams:
    """lost_timeout_s: how long LOST searches before falling back to MANUAL (> 0).
    command_timeout_s: an autopilot decision older than this flies hover (> 0).
    min_target_px: the smallest selection side accepted, in pixels (>= 1).
    notice_s: how long a one-off notice (orbit done, target given up) stays shown.
    max_backoff_s: the distance guard backs off for at most this long at a time (> 0).
    track_in_thread: run the tracker in a worker thread, so that the 100 Hz loop and
    the server keep their timing while a frame is tracked (numpy and OpenCV release the
    GIL), at the price of a thread hop in each frame's latency (`bench/autopilot.py`
    measures both). Never on simulated time, where a frame must be tracked before time
    moves on.
    save_in_thread: write the photos kept in a worker thread, so that the loop never
    waits for the disk (a frame that comes meanwhile is not offered). Off on simulated
    time (`build_station` turns it off on a `SimClock`): time races on while a thread
    writes, and which frames were kept would then depend on the machine's load.
    autopilot: the autopilot's tuning.

    Raises:
        ValueError: a value out of its range.
    """

    lost_timeout_s: float = 3.0
    command_timeout_s: float = 0.5
    min_target_px: float = 8.0
    notice_s: float = 5.0
    max_backoff_s: float = 2.0
    track_in_thread: bool = False
    save_in_thread: bool = True
    autopilot: AutopilotParams = field(default_factory=AutopilotParams)

    def __post_init__(self) -> None:
        for name in ("lost_timeout_s", "command_timeout_s", "notice_s", "max_backoff_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if not (math.isfinite(self.min_target_px) and self.min_target_px >= 1):
            raise ValueError(f"min_target_px must be >= 1, got {self.min_target_px!r}")
