"""The `Tracker` interface and its result.

A tracker is built, then `init(frame, box_px)` on the frame where the user selected the
object, then `update(frame)` on every later frame. It computes only: drawing lives in
`sketchpilot.vision.draw`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx


@dataclass(frozen=True, slots=True)
class TrackResult:
    """What a tracker reports for one frame.

    box_px: the target's box in the frame's pixels (the last good box when lost).
    psr: peak-to-sidelobe ratio of the correlation response (the confidence; the paper
    sees 20-60 on good tracking, under 7 when lost).
    ok: the tracker believes it is on the target (PSR and its other checks): the
        dataset keeps photos of ok frames only.
    peak_px: the response peak's position in the frame, in pixels (x, y).
    held: not ok, but the tracker still holds the target's box: every check passed
        but the one that guards the photos (the learned tracker: the box does not look
        as the target did, as when a ball turns its pattern away). The flight follows
        a held box as an ok one and keeps no photo of it; trackers without such a
        check never hold.
    """

    box_px: BoxPx
    psr: float
    ok: bool
    peak_px: tuple[float, float]
    held: bool = False

    @property
    def on_target(self) -> bool:
        """Ok or held: the flight goes on following the box (not a loss)."""
        return self.ok or self.held


class Tracker(Protocol):
    """A single-object tracker over BGR uint8 images of shape (H, W, 3)."""

    def init(self, image: npt.NDArray[np.uint8], box_px: BoxPx) -> TrackResult: ...

    def update(self, image: npt.NDArray[np.uint8]) -> TrackResult: ...


def check_tracker_args(params: object, params_type: type, rng: object) -> None:
    """Refuse a tracker's settings of another type or random numbers not a numpy Generator.

    Raises:
        ValueError: either is not what the tracker takes.
    """
    if not isinstance(params, params_type):
        raise ValueError(f"params must be {params_type.__name__}, got {type(params).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy Generator, got {type(rng).__name__}")
