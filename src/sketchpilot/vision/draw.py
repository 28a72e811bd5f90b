"""Overlays: a tracker's result drawn on a frame (the tracker itself never draws)."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.vision.tracker import TrackResult

# BGR colours: on target, lost.
OK_BGR = (80, 220, 60)
LOST_BGR = (40, 40, 230)
HELD_BGR = (60, 212, 201)  # followed, but no photo kept (`TrackResult.held`)


def draw_track(
    image: npt.NDArray[np.uint8], result: TrackResult, *, label: bool = True
) -> npt.NDArray[np.uint8]:
    """Draw the box (green when on target, red when lost), the peak and the PSR, in place.

    image: (H, W, 3) uint8 BGR, writable; it is returned for chaining, as in
    `overlay = draw_track(frame.copy(), result)`.

    Raises:
        ValueError: the image is not a writable (H, W, 3) uint8 array.
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3:
        raise ValueError("draw_track needs an (H, W, 3) uint8 BGR image")
    if image.shape[2] != 3 or not image.flags.writeable:
        raise ValueError("draw_track needs a writable (H, W, 3) uint8 BGR image (pass a copy)")
    colour = OK_BGR if result.ok else HELD_BGR if result.held else LOST_BGR
    box = result.box_px
    thickness = max(1, round(min(image.shape[:2]) / 240))
    top_left = (round(box.x), round(box.y))
    bottom_right = (round(box.x_max), round(box.y_max))
    cv2.rectangle(image, top_left, bottom_right, colour, thickness)
    px, py = (round(v) for v in result.peak_px)
    cv2.drawMarker(image, (px, py), colour, cv2.MARKER_CROSS, 4 + 4 * thickness, thickness)
    if label:
        state = "" if result.ok else " held" if result.held else " lost"
        text = f"PSR {result.psr:.1f}{state}"
        origin = (top_left[0], max(12, top_left[1] - 4))
        scale = 0.4 * thickness
        cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), thickness + 2)
        cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thickness)
    return image
