"""`TargetTracker`: the tracker of the selected target, fed the camera's frames.

It keeps the newest frame (a selection is drawn on it), builds a fresh tracker for each
selection, and tracks each new frame, in a worker thread when asked (the thread hop):
numpy and OpenCV release the GIL, so the 100 Hz loop and the server keep their timing
while a frame is tracked. A result for a tracker that was replaced or released while the
frame was tracked is dropped. What the result means for the flight (modes, autopilot,
dataset) is `Flight`'s business.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from sketchpilot.control.loop import TrackStatus
from sketchpilot.control.selection import check_on_frame
from sketchpilot.drone.api import Frame
from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.tracker import Tracker, TrackResult


class TargetTracker:
    """tracker_factory: builds a fresh tracker for each selection.
    in_thread: track in a worker thread (never on simulated time, where a frame must be
    tracked before time moves on).
    """

    def __init__(self, tracker_factory: Callable[[], Tracker], *, in_thread: bool) -> None:
        self._factory = tracker_factory
        self._in_thread = in_thread
        self._tracker: Tracker | None = None
        self._frame: Frame | None = None
        self._result: TrackResult | None = None
        self._result_frame_id = -1

    @property
    def frame(self) -> Frame | None:
        """The newest frame (None before the first)."""
        return self._frame

    @property
    def result(self) -> TrackResult | None:
        """The newest result for the selected target (None: no target)."""
        return self._result

    @property
    def tracking(self) -> bool:
        """A target is selected (and was not released)."""
        return self._tracker is not None

    def status(self) -> TrackStatus | None:
        """The newest result as the page shows it (None: no target)."""
        r = self._result
        if r is None or self._tracker is None:
            return None
        return TrackStatus(self._result_frame_id, r.box_px, r.psr, r.ok, r.held)

    def select(
        self, box_px: BoxPx, image_size_px: tuple[int, int], min_target_px: float
    ) -> tuple[Frame, TrackResult]:
        """Start tracking `box_px` of the newest frame; returns that frame and the first result.

        image_size_px: (width, height) of the image the box was drawn on.
        min_target_px: the smallest side accepted, in pixels.

        Raises:
            CommandRejected: no frame yet, a box outside the image or too small, an
                image size that is not the camera's, or a box the tracker cannot take.
        """
        frame = self._frame
        if frame is None:
            raise CommandRejected("no camera image yet: wait for the video, then select")
        check_on_frame(box_px, image_size_px, (frame.width_px, frame.height_px), min_target_px)
        tracker = self._factory()
        try:
            result = tracker.init(frame.image, box_px)
        except ValueError as exc:
            raise CommandRejected(f"cannot track that selection: {exc}") from None
        self._tracker = tracker
        self._result, self._result_frame_id = result, frame.frame_id
        return frame, result

    def release(self) -> None:
        """Forget the target."""
        self._tracker, self._result = None, None

    async def track(self, frame: Frame) -> TrackResult | None:
        """Keep `frame` as the newest and track the target in it.

        Returns None when no target is selected, or when a new selection (or a release)
        came in while the frame was tracked.

        Raises:
            ValueError, SketchpilotError: the tracker failed (an image of another size,
                say); the target is then still selected.
        """
        self._frame = frame
        tracker = self._tracker
        if tracker is None:
            return None
        if self._in_thread:
            result = await asyncio.to_thread(tracker.update, frame.image)
        else:
            result = tracker.update(frame.image)
        if tracker is not self._tracker:
            return None
        self._result, self._result_frame_id = result, frame.frame_id
        return result
