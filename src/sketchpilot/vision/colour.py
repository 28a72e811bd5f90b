"""A colour-histogram model of the target against its surroundings.

As in Staple (Bertinetto, Valmadre, Golodetz, Miksik, Torr, CVPR 2016): histograms of
quantised BGR colours inside the target's box (foreground) and around it (background)
give each pixel of a search window the likelihood that it belongs to the target,
P(fg | colour) = rho_fg / (rho_fg + rho_bg) with rho the histograms normalised by their
pixel counts. The mean likelihood over a target-sized box about each position is a
response map that complements the correlation filter: it ignores shape, so it holds
through deformation and is not fooled by a dark shadow that shares the target's edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float32]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class ColourParams:
    """Colour model settings; defaults from Staple (CVPR 2016) unless said otherwise.

    bins_per_channel: histogram bins per colour channel, a power of 2 (Staple: 32;
        16 here tracked as well on the benchmark's real video and costs less).
    learning_rate: the histograms' running update rate (0.04).
    merge_factor: the colour response's weight when merged with the correlation
        filter's (0.3); 0 turns the colour model off.
    """

    bins_per_channel: int = 16
    learning_rate: float = 0.04
    merge_factor: float = 0.3

    def __post_init__(self) -> None:
        b = self.bins_per_channel
        if b < 2 or b > 256 or b & (b - 1):
            raise ValueError(f"bins_per_channel must be a power of 2 in [2, 256], got {b}")
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate must be in (0, 1], got {self.learning_rate}")
        if not 0.0 <= self.merge_factor < 1.0:
            raise ValueError(f"merge_factor must be in [0, 1), got {self.merge_factor}")


class ColourModel:
    """Foreground and background colour histograms over a fixed-size search window.

    The window is (h, w) cells of BGR uint8; the target's box covers target_w x
    target_h cells about cell (w // 2, h // 2), as in the correlation filter.
    """

    __slots__ = (
        "_bg",
        "_bg_mask",
        "_box",
        "_fg",
        "_fg_mask",
        "_shift",
        "_size",
        "_xs",
        "_ys",
        "params",
    )

    def __init__(
        self, params: ColourParams, shape: tuple[int, int], target_w: float, target_h: float
    ) -> None:
        self.params = params
        h, w = shape
        self._shift = 8 - int(params.bins_per_channel).bit_length() + 1
        self._ys = np.arange(h)[:, None] - h // 2
        self._xs = np.arange(w)[None, :] - w // 2
        self._size = (target_w, target_h)
        self._fg_mask, self._bg_mask = self._masks(0.0, 0.0)
        self._box = (max(1, round(target_w)), max(1, round(target_h)))
        n_bins = params.bins_per_channel**3
        self._fg = np.zeros(n_bins, np.float32)
        self._bg = np.zeros(n_bins, np.float32)

    def _masks(self, dx: float, dy: float) -> tuple[BoolArray, BoolArray]:
        # Foreground: the box's inner 80 % (its corners are often background);
        # background: the window outside a margin around the box.
        ax, ay = np.abs(self._xs - dx), np.abs(self._ys - dy)
        w, h = self._size
        fg: BoolArray = (ax <= 0.4 * w) & (ay <= 0.4 * h)
        bg: BoolArray = (ax > 0.6 * w) | (ay > 0.6 * h)
        return fg, bg

    def _indices(self, window: npt.NDArray[np.uint8]) -> npt.NDArray[np.intp]:
        q = (window >> self._shift).astype(np.intp)
        bins = self.params.bins_per_channel
        out: npt.NDArray[np.intp] = (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]
        return out

    def _histograms(
        self, window: npt.NDArray[np.uint8], fg_mask: BoolArray, bg_mask: BoolArray
    ) -> tuple[FloatArray, FloatArray]:
        idx = self._indices(window)
        size = self._fg.size
        fg = np.bincount(idx[fg_mask], minlength=size).astype(np.float32)
        bg = np.bincount(idx[bg_mask], minlength=size).astype(np.float32)
        return fg / max(1.0, float(fg.sum())), bg / max(1.0, float(bg.sum()))

    def fit(self, window: npt.NDArray[np.uint8]) -> None:
        """Learn both histograms from the first window."""
        self._fg, self._bg = self._histograms(window, self._fg_mask, self._bg_mask)

    def update(
        self, window: npt.NDArray[np.uint8], shift_cells: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        """One running update from a window with the target (dx, dy) cells off its middle."""
        masks = self._masks(*shift_cells) if shift_cells != (0.0, 0.0) else None
        fg_mask, bg_mask = masks or (self._fg_mask, self._bg_mask)
        fg, bg = self._histograms(window, fg_mask, bg_mask)
        rate = self.params.learning_rate
        self._fg = (1.0 - rate) * self._fg + rate * fg
        self._bg = (1.0 - rate) * self._bg + rate * bg

    def likelihood(self, window: npt.NDArray[np.uint8]) -> FloatArray:
        """P(target | colour) for each cell of a window, (h, w) float32 in [0, 1]."""
        idx = self._indices(window)
        fg, bg = self._fg[idx], self._bg[idx]
        out: FloatArray = (fg / (fg + bg + 1e-6)).astype(np.float32)
        return out

    def respond(self, window: npt.NDArray[np.uint8]) -> FloatArray:
        """The mean likelihood in a target-sized box about each cell, (h, w) float32."""
        box: FloatArray = np.asarray(
            cv2.boxFilter(self.likelihood(window), -1, self._box, borderType=cv2.BORDER_CONSTANT),
            np.float32,
        )
        return box
