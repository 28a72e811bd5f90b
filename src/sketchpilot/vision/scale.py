"""A DSST-style 1-D scale filter (Danelljan, Häger, Khan, Felsberg, BMVC 2014).

Around the target's centre, windows of the target's size times a^n (n = -N/2 .. N/2)
are resampled to one small size and flattened: a (d, N) sample, one column per scale.
A correlation filter over the scale axis (one numerator per feature row, one shared
denominator) learns a 1-D Gaussian output peaked on the current scale; its peak on a
new sample is the change of scale. Sub-step scale comes from a parabola through the
peak and its neighbours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sketchpilot.vision.image import FramePyramid

FloatArray = npt.NDArray[np.float32]
ComplexArray = npt.NDArray[np.complex64]


@dataclass(frozen=True, slots=True)
class ScaleParams:
    """The scale filter's settings; defaults from DSST (BMVC 2014) and fDSST (TPAMI 2017).

    n_scales: scales sampled per frame, odd (fDSST's 17; DSST used 33).
    scale_step: the ratio a between neighbouring scales (DSST: 1.02).
    sigma_factor: the output Gaussian's sigma is sigma_factor * sqrt(n_scales), in
        scale steps (DSST: 1/4).
    learning_rate: the running update's rate (DSST: 0.025).
    regularisation: lambda added to the denominator (DSST: 0.01).
    max_sample_area_px: the area each scale window is resampled to (DSST: 512).
    min_factor, max_factor: bounds on the size relative to the first box.
    """

    n_scales: int = 17
    scale_step: float = 1.02
    sigma_factor: float = 0.25
    learning_rate: float = 0.025
    regularisation: float = 0.01
    max_sample_area_px: int = 512
    min_factor: float = 0.2
    max_factor: float = 5.0

    def __post_init__(self) -> None:
        if self.n_scales < 3 or self.n_scales % 2 == 0:
            raise ValueError(f"n_scales must be odd and >= 3, got {self.n_scales}")
        if not 1.0 < self.scale_step < 2.0:
            raise ValueError(f"scale_step must be in (1, 2), got {self.scale_step}")
        if not self.sigma_factor > 0:
            raise ValueError(f"sigma_factor must be > 0, got {self.sigma_factor}")
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate must be in (0, 1], got {self.learning_rate}")
        if not self.regularisation > 0:
            raise ValueError(f"regularisation must be > 0, got {self.regularisation}")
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
    return float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))


class ScaleFilter:
    """Estimates the target's change of size between frames (see the module docstring)."""

    __slots__ = (
        "_A",
        "_B",
        "_G",
        "_dft_im",
        "_dft_re",
        "_sample_h",
        "_sample_w",
        "_steps",
        "_weights",
        "exponents",
        "params",
    )

    def __init__(self, params: ScaleParams, width_px: float, height_px: float) -> None:
        self.params = params
        n = params.n_scales
        self.exponents = np.arange(n, dtype=np.float64) - n // 2
        sigma = params.sigma_factor * math.sqrt(n)
        g = np.exp(-0.5 * (self.exponents / sigma) ** 2)
        self._G: ComplexArray = np.fft.fft(g).astype(np.complex64)
        self._weights = np.hanning(n + 2)[1:-1].astype(np.float32)
        self._steps = params.scale_step**self.exponents
        # With so few scales a DFT matrix product beats an FFT call.
        k = np.arange(n)
        angle = -2.0 * np.pi * np.outer(k, k) / n
        self._dft_re = np.cos(angle).astype(np.float32)
        self._dft_im = np.sin(angle).astype(np.float32)
        shrink = min(1.0, math.sqrt(params.max_sample_area_px / (width_px * height_px)))
        self._sample_w = max(4, round(width_px * shrink))
        self._sample_h = max(4, round(height_px * shrink))
        self._A: ComplexArray | None = None
        self._B: FloatArray | None = None

    def _sample(
        self, pyramid: FramePyramid, cx: float, cy: float, width_px: float, height_px: float
    ) -> ComplexArray:
        sw, sh = self._sample_w, self._sample_h
        base_k = math.sqrt(width_px * height_px / (sw * sh))
        patches = pyramid.windows(cx, cy, sw, sh, base_k * self._steps)
        x = np.log1p(patches.reshape(self.params.n_scales, sw * sh))
        x -= x.mean(axis=1, keepdims=True)
        norms = np.sqrt(np.sum(x * x, axis=1, keepdims=True))
        x *= self._weights[:, None] / np.maximum(norms, 1e-12)
        # One column per scale: the filter runs along the scale axis.
        columns = np.ascontiguousarray(x.T, np.float32)
        spectrum: ComplexArray = (columns @ self._dft_re) + 1j * (columns @ self._dft_im)
        return spectrum.astype(np.complex64)

    def _learn(self, F: ComplexArray, rate: float | None) -> None:
        A = (self._G[None, :] * np.conj(F)).astype(np.complex64)
        B = np.sum(F.real**2 + F.imag**2, axis=0).astype(np.float32)
        if rate is None or self._A is None or self._B is None:
            self._A, self._B = A, B
        else:
            self._A = ((1.0 - rate) * self._A + rate * A).astype(np.complex64)
            self._B = ((1.0 - rate) * self._B + rate * B).astype(np.float32)

    def fit(
        self, pyramid: FramePyramid, cx: float, cy: float, width_px: float, height_px: float
    ) -> None:
        """Learn the first filter from the target at (cx, cy) of this size."""
        self._learn(self._sample(pyramid, cx, cy, width_px, height_px), None)

    def update(
        self, pyramid: FramePyramid, cx: float, cy: float, width_px: float, height_px: float
    ) -> None:
        """One running update at the target's new position and size."""
        self._learn(self._sample(pyramid, cx, cy, width_px, height_px), self.params.learning_rate)

    def estimate(
        self, pyramid: FramePyramid, cx: float, cy: float, width_px: float, height_px: float
    ) -> float:
        """The target's size now relative to (width_px, height_px): 1.0 means unchanged."""
        if self._A is None or self._B is None:
            raise ValueError("fit the scale filter before using it")
        F = self._sample(pyramid, cx, cy, width_px, height_px)
        spectrum = np.sum(F * self._A, axis=0) / (self._B + self.params.regularisation)
        response = spectrum.real @ self._dft_re + spectrum.imag @ self._dft_im
        best = int(np.argmax(response))
        n = response.size
        offset = 0.0
        if 0 < best < n - 1:
            offset = parabola_offset(
                float(response[best - 1]), float(response[best]), float(response[best + 1])
            )
        return float(self.params.scale_step ** (self.exponents[best] + offset))
