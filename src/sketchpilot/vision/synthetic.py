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
        warped = cv2.warpAffine(
            self._object, place, (p.width_px, p.height_px), flags=cv2.INTER_LINEAR
        )
        ys, xs = np.ogrid[: p.height_px, : p.width_px]
        dist = np.sqrt((xs + 0.5 - cx) ** 2 + (ys + 0.5 - cy) ** 2)
        mask = np.clip(r - dist + 0.5, 0.0, 1.0).astype(np.float32)[:, :, None]
        image = image * (1.0 - mask) + warped * mask
        occluded = p.occluded_frames
        if occluded is not None and occluded[0] <= index < occluded[1]:
            x0, y0 = int(cx - 1.3 * r), int(cy - 1.3 * r)
            x1, y1 = int(cx + 1.3 * r) + 1, int(cy + 1.3 * r) + 1
            image[max(0, y0) : max(0, y1), max(0, x0) : max(0, x1)] = 128.0
        if p.noise_std > 0:
            noise_rng = np.random.default_rng([self._noise_seed, index])
            image = image + noise_rng.normal(0.0, p.noise_std, image.shape)
        out: npt.NDArray[np.uint8] = np.clip(image + 0.5, 0, 255).astype(np.uint8)
        return out
