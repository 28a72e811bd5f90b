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
