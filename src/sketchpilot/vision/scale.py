"""Scale estimation: a small multi-scale search against a running template of the target.

Around the target's centre, windows of the target's size times a^n (n = -N/2 .. N/2,
as DSST samples them: Danelljan, Häger, Khan, Felsberg, BMVC 2014) are resampled to
one small size, log-scaled and normalised. Each is compared with a running template
of the target by normalised correlation, and the best scale, refined by a parabola
through its neighbours, is the change of size.

Why not DSST's 1-D correlation filter over the scale axis: on grey pixels the samples
of neighbouring scales are nearly alike (normalised correlation 0.9 and more), a zoom
does not act as a circular shift along the scale axis, and that filter recovered only a
sixth of a known 6 % zoom in one frame (`tests/unit/vision`); the direct search
recovers it within 1 %.

With `aspect=True` the same search stretches the windows instead (the width times
a^n, the height divided by it), which follows a target that turns in view: a car
seen from above whose box goes from wide to tall as it takes a corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sketchpilot.vision.image import FramePyramid

FloatArray = npt.NDArray[np.float32]

# The narrowest scale sample, in cells.
_MIN_SAMPLE_SIDE = 4


@dataclass(frozen=True, slots=True)
class ScaleParams:
    """The scale search's settings.

    n_scales: scales sampled per frame, odd (fDSST's 17, TPAMI 2017).
    scale_step: the ratio a between neighbouring scales (DSST: 1.02).
    learning_rate: how fast the template follows the target (DSST's scale model
        rate, 0.025).
    max_sample_area_px: the area each scale window is resampled to (DSST: 512).
    min_factor, max_factor: bounds on the size relative to the first box.
    """

    n_scales: int = 17
    scale_step: float = 1.02
    learning_rate: float = 0.025
    max_sample_area_px: int = 512
    min_factor: float = 0.2
    max_factor: float = 5.0

    def __post_init__(self) -> None:
        if self.n_scales < 3 or self.n_scales % 2 == 0:
            raise ValueError(f"n_scales must be odd and >= 3, got {self.n_scales}")
        if not 1.0 < self.scale_step < 2.0:
            raise ValueError(f"scale_step must be in (1, 2), got {self.scale_step}")
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate must be in (0, 1], got {self.learning_rate}")
        if self.max_sample_area_px < 16:
            raise ValueError(f"max_sample_area_px must be >= 16, got {self.max_sample_area_px}")
        if not 0.0 < self.min_factor <= 1.0 <= self.max_factor:
            raise ValueError(
                f"need 0 < min_factor <= 1 <= max_factor, got {self.min_factor}, {self.max_factor}"
            )


def parabola_offset(left: float, centre: float, right: float) -> float:
    """Where a parabola through (-1, left), (0, centre), (1, right) peaks, in [-0.5, 0.5]."""
    curvature = left - 2.0 * centre + right
    if curvature >= 0:
        return 0.0
    return min(max(0.5 * (left - right) / curvature, -0.5), 0.5)


def peak_cells(response: npt.NDArray[np.floating]) -> tuple[float, float]:
    """A correlation response's peak, sub-cell (a parabola through it and each pair of
    neighbours, wrapping round), as (dx, dy) cells from the response's middle."""
    h, w = response.shape
    iy, ix = np.unravel_index(int(np.argmax(response)), response.shape)
    row, col = response[iy], response[:, ix]
    ox = parabola_offset(float(row[ix - 1]), float(row[ix]), float(row[(ix + 1) % w]))
    oy = parabola_offset(float(col[iy - 1]), float(col[iy]), float(col[(iy + 1) % h]))
    return int(ix) - w // 2 + ox, int(iy) - h // 2 + oy


class ScaleSearch:
    """Estimates the target's change of size between frames (see the module docstring)."""

    __slots__ = (
        "_best",
        "_grid_u",
        "_grid_v",
        "_last",
        "_sample_h",
        "_sample_w",
        "_steps",
        "_template",
        "exponents",
        "params",
    )

    def __init__(
        self, params: ScaleParams, width_px: float, height_px: float, *, aspect: bool = False
    ) -> None:
        if not isinstance(params, ScaleParams):
            raise ValueError(f"params must be ScaleParams, got {type(params).__name__}")
        if not (width_px > 0 and height_px > 0):
            raise ValueError(f"the target size must be positive, got {width_px}x{height_px}")
        self.params = params
        n = params.n_scales
        self.exponents = np.arange(n, dtype=np.float64) - n // 2
        self._steps = params.scale_step**self.exponents
        shrink = min(1.0, math.sqrt(params.max_sample_area_px / (width_px * height_px)))
        self._sample_w = max(_MIN_SAMPLE_SIDE, round(width_px * shrink))
        self._sample_h = max(_MIN_SAMPLE_SIDE, round(height_px * shrink))
        self._template: FloatArray | None = None
        self._last: FloatArray | None = None
        self._best = self.params.n_scales // 2
        # Sampling offsets in cells of every scale's window, built once.
        us = (np.arange(self._sample_w) - self._sample_w // 2).astype(np.float32)
        vs = (np.arange(self._sample_h) - self._sample_h // 2).astype(np.float32)
        steps = self._steps.astype(np.float32)[:, None, None]
        # A thin box's sample is wider than the box in cells (at least 4 a side): stretch
        # the grid per axis so that the sample still covers the box. (Other boxes keep
        # square cells; their samples' shape is the box's to within rounding.)
        stretch = 1.0
        if min(self._sample_w, self._sample_h) == _MIN_SAMPLE_SIDE:
            stretch = math.sqrt((width_px / height_px) * (self._sample_h / self._sample_w))
        u_grid = np.broadcast_to(us[None, None, :], (1, self._sample_h, us.size)) * stretch
        v_grid = np.broadcast_to(vs[None, :, None], (1, vs.size, self._sample_w)) / stretch
        self._grid_u = (steps * u_grid).astype(np.float32)
        self._grid_v = ((1.0 / steps if aspect else steps) * v_grid).astype(np.float32)

    def _samples(
        self,
        pyramid: FramePyramid,
        cx: float,
        cy: float,
        width_px: float,
        height_px: float,
        stretch: float = 1.0,
    ) -> FloatArray:
        """One normalised row per scale, (n_scales, sample area); `stretch` widens them."""
        base_k = math.sqrt(width_px * height_px / (self._sample_w * self._sample_h))
        grid_u, grid_v = self._grid_u, self._grid_v
        if stretch != 1.0:
            grid_u, grid_v = grid_u * np.float32(stretch), grid_v / np.float32(stretch)
        patches = pyramid.sample(cx, cy, base_k, grid_u, grid_v)
        x = np.log1p(patches.reshape(self.params.n_scales, -1))
        x -= x.mean(axis=1, keepdims=True)
        x /= np.maximum(np.sqrt(np.sum(x * x, axis=1, keepdims=True)), 1e-12)
        out: FloatArray = x.astype(np.float32, copy=False)
        return out

    def _learn(self, sample: FloatArray, rate: float | None) -> None:
        if rate is None or self._template is None:
            self._template = sample.copy()
            return
        blended = (1.0 - rate) * self._template + rate * sample
        norm = max(float(np.linalg.norm(blended)), 1e-12)
        self._template = (blended / norm).astype(np.float32)

    def fit(
        self, pyramid: FramePyramid, cx: float, cy: float, width_px: float, height_px: float
    ) -> None:
        """Learn the first template from the target at (cx, cy) of this size."""
        samples = self._samples(pyramid, cx, cy, width_px, height_px)
        self._learn(samples[self.params.n_scales // 2], None)
        self._last = samples

    def estimate(
        self,
        pyramid: FramePyramid,
        cx: float,
        cy: float,
        width_px: float,
        height_px: float,
        stretch: float = 1.0,
    ) -> float:
        """The target's size now relative to (width_px, height_px): 1.0 means unchanged.

        With `aspect`, the change of stretch instead, relative to `stretch` (the width
        over the first box's width at the same area). Call `learn_estimated` afterwards
        to update the template with what was found.

        Raises:
            ValueError: called before `fit`.
        """
        if self._template is None:
            raise ValueError("fit the scale search before using it")
        samples = self._samples(pyramid, cx, cy, width_px, height_px, stretch)
        scores = samples @ self._template
        best = int(np.argmax(scores))
        offset = 0.0
        if 0 < best < scores.size - 1:
            offset = parabola_offset(
                float(scores[best - 1]), float(scores[best]), float(scores[best + 1])
            )
        self._last = samples
        self._best = best
        return float(self.params.scale_step ** (self.exponents[best] + offset))

    def learn_estimated(self) -> None:
        """Update the template with the sample at the scale the last `estimate` chose.

        The sample is the one already cut for the estimate (within half a scale step of
        the chosen size), which saves cutting the target's window again.
        """
        if self._last is None:
            raise ValueError("call estimate before learn_estimated")
        self._learn(self._last[self._best], self.params.learning_rate)
