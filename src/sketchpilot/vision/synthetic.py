"""Synthetic tracking sequences with exact ground truth, for tests and benchmarks.

A textured disc (the target) moves along a smooth random path over a textured
background, turns about its centre and changes size, while the background pans as if
the camera moved; sensor noise is added to each frame. A disc keeps the same box
whatever its turn, so the ground truth is exact: the box of its circle. An optional
occluder (a flat grey card) can cover the target for a span of frames.

Everything random comes from the Generator given to `SyntheticScene`; a frame can be
rendered in any order and is the same each time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx


@dataclass(frozen=True, slots=True)
class SyntheticParams:
    """One synthetic sequence.

    width_px, height_px: frame size. n_frames: frames in the sequence.
    radius_px: the target's radius on the first frame.
    scale_end: its size on the last frame relative to the first (1.5 = 50 % larger).
    turn_end_rad: how far it has turned about its centre by the last frame.
    path_px: the amplitude of its motion (x, y) about the frame's middle.
    pan_px_per_frame: how far the background slides per frame (camera motion).
    noise_std: standard deviation of the per-pixel noise, in grey levels.
    occluded_frames: (start, stop): frames start .. stop - 1 (0-based) have the
        target covered by a flat card, or None.
    """

    width_px: int = 640
    height_px: int = 360
    n_frames: int = 120
    radius_px: float = 30.0
    scale_end: float = 1.5
    turn_end_rad: float = 0.6
    path_px: tuple[float, float] = (160.0, 80.0)
    pan_px_per_frame: float = 1.0
    noise_std: float = 3.0
    occluded_frames: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.width_px < 16 or self.height_px < 16:
            raise ValueError(
                f"width_px and height_px must be at least 16, got {self.width_px}x{self.height_px}"
            )
        if self.n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {self.n_frames}")
        if not self.radius_px >= 2:
            raise ValueError(f"radius_px must be >= 2, got {self.radius_px}")
        if not 0.1 <= self.scale_end <= 10:
            raise ValueError(f"scale_end must be in [0.1, 10], got {self.scale_end}")
        if not all(math.isfinite(v) for v in (self.turn_end_rad, self.pan_px_per_frame)):
            raise ValueError("turn_end_rad and pan_px_per_frame must be finite")
        if not self.noise_std >= 0:
            raise ValueError(f"noise_std must be >= 0, got {self.noise_std}")
        if self.occluded_frames is not None:
            start, stop = self.occluded_frames
            if not 0 <= start < stop:
                raise ValueError(
                    f"occluded_frames must be (start, stop), 0 <= start < stop, got {start}, {stop}"
                )


def _texture(rng: np.random.Generator, height: int, width: int) -> npt.NDArray[np.float32]:
    """Coloured noise summed over a few octaves of blur, (h, w, 3) in 0..255."""
    out = np.zeros((height, width, 3), np.float32)
    for sigma, weight in ((1.0, 0.5), (3.0, 1.0), (8.0, 1.5)):
        layer = rng.uniform(-1.0, 1.0, (height, width, 3)).astype(np.float32)
        layer = np.asarray(cv2.GaussianBlur(layer, (0, 0), sigma), np.float32)
        layer /= float(np.abs(layer).max()) + 1e-6
        out += weight * layer
    out -= out.min()
    out *= 255.0 / (float(out.max()) + 1e-6)
    return out


def _paste_disc(
    image: npt.NDArray[np.float32],
    texture: npt.NDArray[np.float32],
    place: npt.NDArray[np.float64],
    cx: float,
    cy: float,
    radius_px: float,
) -> npt.NDArray[np.float32]:
    """The image with a disc of `texture` (warped by the 2x3 `place`) at (cx, cy), anti-aliased."""
    h, w = image.shape[:2]
    warped = cv2.warpAffine(texture, place, (w, h), flags=cv2.INTER_LINEAR)
    ys, xs = np.ogrid[:h, :w]
    dist = np.sqrt((xs + 0.5 - cx) ** 2 + (ys + 0.5 - cy) ** 2)
    mask = np.clip(radius_px - dist + 0.5, 0.0, 1.0).astype(np.float32)[:, :, None]
    out: npt.NDArray[np.float32] = image * (1.0 - mask) + warped * mask
    return out


def _finish(
    image: npt.NDArray[np.floating[Any]], noise_std: float, seed: int, index: int
) -> npt.NDArray[np.uint8]:
    """Frame `index` with its sensor noise (the same each time it is rendered), as uint8."""
    if noise_std > 0:
        noise_rng = np.random.default_rng([seed, index])
        image = image + noise_rng.normal(0.0, noise_std, image.shape)
    out: npt.NDArray[np.uint8] = np.clip(image + 0.5, 0, 255).astype(np.uint8)
    return out


class SyntheticScene:
    """Renders the frames of one synthetic sequence and their ground-truth boxes."""

    def __init__(self, params: SyntheticParams, rng: np.random.Generator) -> None:
        if not isinstance(params, SyntheticParams):
            raise ValueError(f"params must be SyntheticParams, got {type(params).__name__}")
        self.params = params
        p = params
        self._noise_seed = int(rng.integers(0, 2**31))
        max_r = p.radius_px * max(1.0, p.scale_end)
        self._tex_side = math.ceil(2 * max_r * 1.5) + 4
        self._object = _texture(rng, self._tex_side, self._tex_side)
        pan = abs(p.pan_px_per_frame) * p.n_frames
        self._bg_margin = math.ceil(pan) + 2
        self._background = _texture(
            rng, p.height_px + self._bg_margin, p.width_px + self._bg_margin
        )
        # Darken the background a little so the target stands out as a real one would.
        self._background *= 0.8
        self._phase = rng.uniform(0.0, 2.0 * math.pi, size=2)
        self._cycles = rng.uniform(0.5, 1.0, size=2)
        self._pan_angle = rng.uniform(0.0, 2.0 * math.pi)

    @property
    def n_frames(self) -> int:
        return self.params.n_frames

    def box(self, index: int) -> BoxPx:
        """The target's box in frame `index` (0-based)."""
        cx, cy, r, _ = self._pose(index)
        return BoxPx(cx - r, cy - r, 2 * r, 2 * r)

    def _pose(self, index: int) -> tuple[float, float, float, float]:
        p = self.params
        if not 0 <= index < p.n_frames:
            raise ValueError(f"frame index must be in [0, {p.n_frames}), got {index}")
        t = index / max(1, p.n_frames - 1)
        cx = p.width_px / 2 + p.path_px[0] * math.sin(
            2 * math.pi * self._cycles[0] * t + self._phase[0]
        )
        cy = p.height_px / 2 + p.path_px[1] * math.sin(
            2 * math.pi * self._cycles[1] * t + self._phase[1]
        )
        r = p.radius_px * p.scale_end**t
        return cx, cy, r, p.turn_end_rad * t

    def frame(self, index: int) -> npt.NDArray[np.uint8]:
        """Frame `index` (0-based), (height, width, 3) uint8 BGR."""
        p = self.params
        cx, cy, r, turn = self._pose(index)
        shift = p.pan_px_per_frame * index
        ox = self._bg_margin / 2 + shift * math.cos(self._pan_angle) / 2
        oy = self._bg_margin / 2 + shift * math.sin(self._pan_angle) / 2
        move = np.array([[1.0, 0.0, -ox], [0.0, 1.0, -oy]])
        image = cv2.warpAffine(
            self._background,
            move,
            (p.width_px, p.height_px),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REFLECT,
        )
        # The disc: the object texture turned and scaled about its middle, then placed.
        zoom = r / (self._tex_side / 3)
        c = self._tex_side / 2
        place = cv2.getRotationMatrix2D((c, c), math.degrees(turn), zoom)
        place[:, 2] += np.array([cx - c, cy - c])
        image = _paste_disc(
            np.asarray(image, np.float32), self._object, np.asarray(place), cx, cy, r
        )
        occluded = p.occluded_frames
        if occluded is not None and occluded[0] <= index < occluded[1]:
            x0, y0 = int(cx - 1.3 * r), int(cy - 1.3 * r)
            x1, y1 = int(cx + 1.3 * r) + 1, int(cy + 1.3 * r) + 1
            image[max(0, y0) : max(0, y1), max(0, x0) : max(0, x1)] = 128.0
        return _finish(image, p.noise_std, self._noise_seed, index)


@dataclass(frozen=True, slots=True)
class CrossingParams:
    """A target that passes behind a textured vertical bar (a post, a tree, a pole).

    The textured disc moves in a straight line from left to right at a steady speed
    over a textured background; a bar with a texture of its own stands in front of it,
    from the top of the frame to the bottom, so the disc is hidden for a span of frames
    and comes out on the other side.

    width_px, height_px: frame size. n_frames: frames in the sequence.
    radius_px: the disc's radius.
    start_x_px: the disc's centre on the first frame (its y is the frame's middle).
    speed_px_per_frame: how far it moves right each frame.
    bar_x_px, bar_width_px: the bar's centre and width.
    noise_std: standard deviation of the per-pixel noise, in grey levels.
    """

    width_px: int = 320
    height_px: int = 180
    n_frames: int = 80
    radius_px: float = 12.0
    start_x_px: float = 60.0
    speed_px_per_frame: float = 2.5
    bar_x_px: float = 160.0
    bar_width_px: float = 50.0
    noise_std: float = 3.0

    def __post_init__(self) -> None:
        if self.width_px < 16 or self.height_px < 16 or self.n_frames < 1:
            raise ValueError("need a frame of at least 16x16 px and at least one frame")
        if not self.radius_px >= 2:
            raise ValueError(f"radius_px must be >= 2, got {self.radius_px}")
        if not self.bar_width_px > 0:
            raise ValueError(f"bar_width_px must be > 0, got {self.bar_width_px}")
        if not self.noise_std >= 0:
            raise ValueError(f"noise_std must be >= 0, got {self.noise_std}")


class CrossingScene:
    """Renders a `CrossingParams` sequence: frames, the disc's box, how much of it shows."""

    def __init__(self, params: CrossingParams, rng: np.random.Generator) -> None:
        if not isinstance(params, CrossingParams):
            raise ValueError(f"params must be CrossingParams, got {type(params).__name__}")
        self.params = params
        p = params
        self._noise_seed = int(rng.integers(0, 2**31))
        self._side = math.ceil(2 * p.radius_px) + 4
        self._object = _texture(rng, self._side, self._side)
        self._background = 0.8 * _texture(rng, p.height_px, p.width_px)
        self._bar = _texture(rng, p.height_px, math.ceil(p.bar_width_px))
        xs = np.arange(p.width_px) + 0.5
        self._bar_cols = np.abs(xs - p.bar_x_px) <= p.bar_width_px / 2

    @property
    def n_frames(self) -> int:
        return self.params.n_frames

    def _centre(self, index: int) -> tuple[float, float]:
        p = self.params
        if not 0 <= index < p.n_frames:
            raise ValueError(f"frame index must be in [0, {p.n_frames}), got {index}")
        return p.start_x_px + p.speed_px_per_frame * index, p.height_px / 2

    def box(self, index: int) -> BoxPx:
        """The disc's whole box in frame `index` (0-based), hidden or not."""
        cx, cy = self._centre(index)
        r = self.params.radius_px
        return BoxPx(cx - r, cy - r, 2 * r, 2 * r)

    def visible_share(self, index: int) -> float:
        """The share of the disc's width not behind the bar, in [0, 1]."""
        cx, _ = self._centre(index)
        p = self.params
        lo, hi = cx - p.radius_px, cx + p.radius_px
        bar_lo, bar_hi = p.bar_x_px - p.bar_width_px / 2, p.bar_x_px + p.bar_width_px / 2
        hidden = max(0.0, min(hi, bar_hi) - max(lo, bar_lo))
        return 1.0 - hidden / (hi - lo)

    def frame(self, index: int) -> npt.NDArray[np.uint8]:
        """Frame `index` (0-based), (height, width, 3) uint8 BGR."""
        p = self.params
        cx, cy = self._centre(index)
        c = self._side / 2
        place = np.array([[1.0, 0.0, cx - c], [0.0, 1.0, cy - c]])
        image = _paste_disc(self._background, self._object, place, cx, cy, p.radius_px)
        # The bar stands in front of everything.
        image[:, self._bar_cols] = self._bar[:, : int(np.count_nonzero(self._bar_cols))]
        return _finish(image, p.noise_std, self._noise_seed, index)
