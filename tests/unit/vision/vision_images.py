"""Textured test images for the tracker tests, made on the spot (no data files)."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt


def textured_frame(
    rng: np.random.Generator, height: int = 240, width: int = 320, blur: float = 1.5
) -> npt.NDArray[np.uint8]:
    """Smooth random texture, (height, width, 3) uint8 BGR."""
    noise = rng.uniform(0, 255, (height, width, 3)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), blur)
    smooth -= smooth.min()
    smooth *= 255.0 / smooth.max()
    return smooth.astype(np.uint8)


def shifted(image: npt.NDArray[np.uint8], dx: float, dy: float) -> npt.NDArray[np.uint8]:
    """The image moved by (dx, dy) pixels, edges reflected."""
    matrix = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]])
    h, w = image.shape[:2]
    out = cv2.warpAffine(
        image, matrix, (w, h), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT
    )
    return np.asarray(out, np.uint8)


def zoomed(
    image: npt.NDArray[np.uint8], factor: float, cx: float, cy: float
) -> npt.NDArray[np.uint8]:
    """The image scaled by `factor` about the point (cx, cy), edges reflected."""
    h, w = image.shape[:2]
    matrix = np.array([[factor, 0.0, cx * (1 - factor)], [0.0, factor, cy * (1 - factor)]])
    out = cv2.warpAffine(
        image, matrix, (w, h), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT
    )
    return np.asarray(out, np.uint8)


def turning_ball(
    rng: np.random.Generator, n_frames: int, texture_px_per_frame: int = 1
) -> tuple[list[npt.NDArray[np.uint8]], list[tuple[float, float, float]]]:
    """A black-and-white ball whose texture slides across it, as it does when a drone
    circles a real ball, on a dull textured wall; and the ball's (cx, cy, radius) a frame.

    (320, 240) BGR frames; the ball itself drifts slowly to the right.
    """
    wall = 0.35 * textured_frame(rng, blur=3.0).astype(np.float32)
    wall += 0.65 * np.array([120.0, 110.0, 100.0], np.float32)
    ys, xs = np.mgrid[:240, :320]
    pattern = textured_frame(rng, 240, 640, blur=4.0)[..., 0]
    spots = np.where(pattern > 128, 235, 20).astype(np.uint8)
    frames, balls = [], []
    for k in range(n_frames):
        cx, cy, radius = 160.0 + 0.3 * k, 120.0, 30.0
        inside = (xs - cx) ** 2 + (ys - cy) ** 2 <= radius**2
        texture = np.roll(spots, -texture_px_per_frame * k, axis=1)[:, :320]
        image = wall.astype(np.uint8)
        image[inside] = texture[inside][:, None]
        frames.append(image)
        balls.append((cx, cy, radius))
    return frames, balls
