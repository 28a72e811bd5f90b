"""Checking the frames and boxes a tracker is given, and cutting windows out of frames.

Trackers accept (H, W, 3) uint8 BGR frames, as `sketchpilot.drone.api.Frame` carries.
As a documented convenience they also accept grey (H, W) or (H, W, 1) uint8 frames
and (H, W, 4) BGRA frames (the alpha channel is ignored). Anything else is a
`ValueError` that says what was wrong.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import BoxPx

_CHANNELS_TO_GREY = {3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}


def to_grey(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """The frame as one grey channel, (H, W) uint8.

    Raises:
        ValueError: not a numpy array, not uint8, empty, or not (H, W), (H, W, 1),
            (H, W, 3) or (H, W, 4).
    """
    if not isinstance(image, np.ndarray):
        raise ValueError(f"a frame must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ValueError(f"a frame must be uint8, got {image.dtype}")
    if image.size == 0:
        raise ValueError(f"a frame must not be empty, got shape {image.shape}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        grey = image
    elif image.ndim == 3 and image.shape[2] in _CHANNELS_TO_GREY:
        grey = np.asarray(cv2.cvtColor(image, _CHANNELS_TO_GREY[image.shape[2]]), np.uint8)
    else:
        raise ValueError(
            f"a frame must be (H, W, 3) BGR, (H, W, 4) BGRA or (H, W) grey, got shape {image.shape}"
        )
    return np.ascontiguousarray(grey)


def to_bgr(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """The frame as (H, W, 3) uint8 BGR (grey is repeated, alpha dropped); see `to_grey`."""
    is_u8 = isinstance(image, np.ndarray) and image.dtype == np.uint8
    if is_u8 and image.size > 0 and image.ndim == 3 and image.shape[2] == 3:
        return image
    grey = to_grey(image)  # validates, and says what is wrong
    if image.ndim == 3 and image.shape[2] == 4:
        return np.ascontiguousarray(image[:, :, :3])
    return np.asarray(cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), np.uint8)


def box_in_frame(box_px: BoxPx, width_px: int, height_px: int) -> BoxPx:
    """The part of a selection box inside the frame (a box partly outside is clipped).

    Raises:
        ValueError: `box_px` is not a BoxPx.
        CommandRejected: no part of the box, or less than one pixel a side, is inside.
    """
    if not isinstance(box_px, BoxPx):
        raise ValueError(f"the box must be a BoxPx, got {type(box_px).__name__}")
    clipped = box_px.clipped(width_px, height_px)
    if clipped is None or clipped.w < 1.0 or clipped.h < 1.0:
        raise CommandRejected(
            f"the box (x={box_px.x:g}, y={box_px.y:g}, w={box_px.w:g}, h={box_px.h:g}) "
            f"is not inside the {width_px}x{height_px} frame"
        )
    return clipped


def grey_float(pixels: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
    """A window, (h, w) grey or (h, w, 3) BGR uint8, as (h, w) grey float32."""
    if pixels.ndim == 3:
        pixels = np.asarray(cv2.cvtColor(pixels, cv2.COLOR_BGR2GRAY), np.uint8)
    return pixels.astype(np.float32)


class FramePyramid:
    """One frame, (H, W) grey or (H, W, 3) BGR uint8, and its halvings, built lazily.

    A tracker builds one per frame and cuts every window of that frame from it, so
    the halvings are computed at most once per frame. Grey windows of a BGR frame are
    converted window by window, which costs less than converting the whole frame.

    local: a tracker that cuts only a window or two a frame (`window` and `window_u8`)
    has just the pixels under each window halved, the same pixels as the whole
    frame's halvings (halving a whole 640x360 BGR frame costs about 0.07 ms, 0.16 ms
    at 1280x720: a tenth of the learned tracker's mean update on a box over 48 px,
    where its window needs a halving); `sample` halves whole frames.
    """

    __slots__ = ("_levels", "_local")

    def __init__(self, grey: npt.NDArray[np.uint8], local: bool = False) -> None:
        self._levels: list[npt.NDArray[np.uint8]] = [grey]
        self._local = local

    @property
    def width_px(self) -> int:
        return int(self._levels[0].shape[1])

    @property
    def height_px(self) -> int:
        return int(self._levels[0].shape[0])

    def _level(self, index: int) -> npt.NDArray[np.uint8]:
        while len(self._levels) <= index:
            # Each halving averages 2x2 blocks, so level pixel i spans [2i, 2i + 2) of
            # the level below (an odd last row or column is dropped). OpenCV's pyrDown
            # would smooth more, but on BGR frames it costs several times as much.
            below = self._levels[-1]
            h, w = below.shape[0] // 2, below.shape[1] // 2
            half = cv2.resize(below[: 2 * h, : 2 * w], (w, h), interpolation=cv2.INTER_AREA)
            self._levels.append(np.asarray(half, np.uint8))
        return self._levels[index]

    def _index_for(self, px_per_cell: float) -> tuple[int, tuple[int, int]]:
        """The level to sample at px_per_cell, and that level's (height, width)."""
        # Bilinear sampling aliases when shrinking by more than 2, so sample from a
        # halved frame until it no longer is.
        index = 0
        h, w = self._levels[0].shape[:2]
        while px_per_cell / 2.0**index > 2.0 and min(h, w) >= 8:
            index += 1
            h, w = h // 2, w // 2
        return index, (h, w)

    def _level_for(self, px_per_cell: float) -> tuple[npt.NDArray[np.uint8], float]:
        index, _ = self._index_for(px_per_cell)
        return self._level(index), 2.0**index

    def _part_of_level(
        self, index: int, shape: tuple[int, int], x0: float, y0: float, x1: float, y1: float
    ) -> tuple[npt.NDArray[np.uint8], int, int]:
        """The part of level `index` (of `shape`) that sampling within [x0, x1] x
        [y0, y1] of it reads, and where that part starts (x, y), halved from the frame's
        pixels under it alone (see `local`)."""
        h, w = shape
        # (bilinear reads a pixel either side; one more for OpenCV's fixed point; at
        # least two a side, as OpenCV samples a part one pixel wide a little otherwise)
        left = min(max(math.floor(x0) - 2, 0), w - 2)
        top = min(max(math.floor(y0) - 2, 0), h - 2)
        right = max(min(math.floor(x1) + 3, w), left + 2)
        bottom = max(min(math.floor(y1) + 3, h), top + 2)
        n = 2**index
        part = self._levels[0][top * n : bottom * n, left * n : right * n]
        for _ in range(index):
            half_w, half_h = part.shape[1] // 2, part.shape[0] // 2
            half = cv2.resize(part, (half_w, half_h), interpolation=cv2.INTER_AREA)
            part = np.asarray(half, np.uint8)
        return part, left, top

    def sample(
        self,
        cx: float,
        cy: float,
        px_per_cell: float,
        grid_u: npt.NDArray[np.float32],
        grid_v: npt.NDArray[np.float32],
    ) -> npt.NDArray[np.float32]:
        """Sample the frame, in grey, at (cx + px_per_cell * grid_u, cy + px_per_cell * grid_v).

        grid_u, grid_v: offsets in cells from the centre, any shape (they are reshaped
        to 2-D for OpenCV and back); the result has their shape, float32. The centre
        and coordinates follow `window`.
        """
        src, level_scale = self._level_for(px_per_cell)
        k = px_per_cell / level_scale
        shape = grid_u.shape
        flat_u = grid_u.reshape(-1, shape[-1])
        flat_v = grid_v.reshape(-1, shape[-1])
        map_x = (flat_u * np.float32(k) + np.float32(cx / level_scale - 0.5)).astype(np.float32)
        map_y = (flat_v * np.float32(k) + np.float32(cy / level_scale - 0.5)).astype(np.float32)
        sampled = cv2.remap(src, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return grey_float(np.asarray(sampled, np.uint8)).reshape(shape)

    def window(
        self, cx: float, cy: float, out_w: int, out_h: int, px_per_cell: float
    ) -> npt.NDArray[np.float32]:
        """As `window_u8`, in grey, (out_h, out_w) float32."""
        return grey_float(self.window_u8(cx, cy, out_w, out_h, px_per_cell))

    def window_u8(
        self, cx: float, cy: float, out_w: int, out_h: int, px_per_cell: float
    ) -> npt.NDArray[np.uint8]:
        """A window resampled from the frame, (out_h, out_w) (or (out_h, out_w, 3)) uint8.

        The centre of output pixel (out_w // 2, out_h // 2) lies at (cx, cy), in
        continuous image coordinates (pixel i spans [i, i + 1)); px_per_cell is the
        number of image pixels per output pixel (1 keeps the resolution, 2 halves it).
        Beyond the frame's edge the edge pixels repeat, so a window may be larger than
        the frame or hang over its border.
        """
        index, shape = self._index_for(px_per_cell)
        level_scale = 2.0**index
        k = px_per_cell / level_scale
        # Continuous coordinates halve with each level; OpenCV centres pixel i on i.
        x0 = cx / level_scale - 0.5 - k * (out_w // 2)
        y0 = cy / level_scale - 0.5 - k * (out_h // 2)
        if self._local and index > 0:
            x1, y1 = x0 + k * (out_w - 1), y0 + k * (out_h - 1)
            src, left, top = self._part_of_level(index, shape, x0, y0, x1, y1)
            x0, y0 = x0 - left, y0 - top
        else:
            src = self._level(index)
        matrix = np.array([[k, 0.0, x0], [0.0, k, y0]], dtype=np.float64)
        window = cv2.warpAffine(
            src,
            matrix,
            (out_w, out_h),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
        return np.asarray(window, np.uint8)


def check_frame_size(pyramid: FramePyramid, expected_hw: tuple[int, int]) -> None:
    """Raise ValueError unless the frame is (height, width) = expected_hw, as at init."""
    if (pyramid.height_px, pyramid.width_px) != expected_hw:
        raise ValueError(
            f"frame size changed from {expected_hw[1]}x{expected_hw[0]} to "
            f"{pyramid.width_px}x{pyramid.height_px}; init the tracker again"
        )
