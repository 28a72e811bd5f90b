"""A colour-histogram model of the target against its surroundings.

As in Staple (Bertinetto, Valmadre, Golodetz, Miksik, Torr, CVPR 2016): histograms of
quantised BGR colours inside the target's box (foreground) and around it (background)
give each pixel of a search window the likelihood that it belongs to the target,
P(fg | colour) = rho_fg / (rho_fg + rho_bg) with rho the histograms normalised by their
pixel counts. The mean likelihood over a target-sized box about each position is a
response map that complements the correlation filter: it ignores shape, so it holds
through deformation and is not fooled by a dark shadow that shares the target's edges.

The likelihood map also gives the target's silhouette: where the model separates the
target from its surroundings well (a high foreground/background contrast, as a
black-and-white ball has against a wall), the blob of likely pixels under the box says
where the target's centre is and how large it is, whatever its texture does. A target
whose colours its surroundings share (a person in a busy street) has a low contrast,
and the silhouette is then not used.
"""

from __future__ import annotations

import math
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

    first_share: each update pulls the target's histogram back toward the first
        frame's by this share (0.02, not Staple's; with learning_rate 0.04 about a third
        of the model stays the first frame's): measured on orbits in the simulator and
        on the real sequences, it keeps a box that slid part-way off the target from
        teaching the model the wall's colours.

    The silhouette check (not Staple's; measured with bench/orbit_tracking.py and
    bench/tracker.py):

    min_contrast, full_contrast: the foreground/background contrast (mean likelihood
        inside the box's middle minus around it, in [-1, 1]) at which the silhouette
        starts to count, and at which it counts fully (0.55, 0.7). Measured: a ball on a
        wall 0.7-0.9, a walking person in a street 0.4 on average (at most 0.54).
    blob_threshold: the likelihood above which a pixel belongs to the silhouette (0.5).
    centre_extent, size_extent: the silhouette is looked for in the box grown by these
        factors, for its centre (1.3) and for its size (1.6).
    centre_pull: the share of the way from the filter's peak to the silhouette's
        centre the box moves at full contrast (0.5); 0 turns the pull off.
    size_pull: the share (as an exponent) of the silhouette's change of size the box
        takes each frame at full contrast (0.4); 0 turns it off.
    max_scale_change: while the silhouette counts, the largest change of size the scale
        search may make in one frame (1.02, one scale step): a turning texture
        otherwise makes it jump by 15 % in a frame.
    connected: the silhouette is the connected blob that covers most of the box's
        middle, not every likely pixel about it (True): a bookshelf's white books
        beside the ball otherwise drag the box onto them.
    """

    bins_per_channel: int = 16
    learning_rate: float = 0.04
    merge_factor: float = 0.3
    first_share: float = 0.02
    min_contrast: float = 0.55
    full_contrast: float = 0.7
    blob_threshold: float = 0.5
    centre_extent: float = 1.3
    size_extent: float = 1.6
    centre_pull: float = 0.5
    size_pull: float = 0.4
    max_scale_change: float = 1.02
    connected: bool = True

    def __post_init__(self) -> None:
        b = self.bins_per_channel
        if b < 2 or b > 256 or b & (b - 1):
            raise ValueError(f"bins_per_channel must be a power of 2 in [2, 256], got {b}")
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate must be in (0, 1], got {self.learning_rate}")
        if not 0.0 <= self.merge_factor < 1.0:
            raise ValueError(f"merge_factor must be in [0, 1), got {self.merge_factor}")
        if not 0.0 <= self.first_share <= 1.0:
            raise ValueError(f"first_share must be in [0, 1], got {self.first_share}")
        if not -1.0 <= self.min_contrast < self.full_contrast <= 1.0:
            raise ValueError(
                "need -1 <= min_contrast < full_contrast <= 1, "
                f"got {self.min_contrast}, {self.full_contrast}"
            )
        if not 0.0 < self.blob_threshold < 1.0:
            raise ValueError(f"blob_threshold must be in (0, 1), got {self.blob_threshold}")
        for name in ("centre_extent", "size_extent"):
            value = getattr(self, name)
            if not 0.5 <= value <= 2.0:
                raise ValueError(f"{name} must be in [0.5, 2], got {value}")
        for name in ("centre_pull", "size_pull"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        if not 1.0 <= self.max_scale_change <= 2.0:
            raise ValueError(f"max_scale_change must be in [1, 2], got {self.max_scale_change}")


@dataclass(frozen=True, slots=True)
class Silhouette:
    """The target's blob of likely pixels in one window, about a given position.

    contrast: mean likelihood inside the box's middle minus around it, in [-1, 1].
    weight: how much the silhouette counts, in [0, 1] (0 below min_contrast).
    offset_cells: from the given position to the blob's centre (dx, dy), in cells;
        None when the blob is too small to say.
    size_ratio: the blob's size over the box's, compared with the same at fit; None
        when unknown.
    """

    contrast: float
    weight: float
    offset_cells: tuple[float, float] | None
    size_ratio: float | None


class ColourModel:
    """Foreground and background colour histograms over a fixed-size search window.

    The window is (h, w) cells of BGR uint8; the target's box covers target_w x
    target_h cells about cell (w // 2, h // 2), as in the correlation filter.
    """

    __slots__ = (
        "_area0",
        "_bg",
        "_bg_mask",
        "_box",
        "_fg",
        "_fg0",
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
        self._fg0 = self._fg
        self._bg = np.zeros(n_bins, np.float32)
        self._area0 = 0.0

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
        self._fg0 = self._fg
        self._area0 = self._blob_area(self.likelihood(window), 0.0, 0.0)

    def _region(self, dx: float, dy: float, extent: float) -> BoolArray:
        w, h = self._size
        half_w, half_h = 0.5 * extent * w, 0.5 * extent * h
        region: BoolArray = (np.abs(self._xs - dx) <= half_w) & (np.abs(self._ys - dy) <= half_h)
        return region

    def _blob_area(self, likelihood: FloatArray, dx: float, dy: float) -> float:
        """The share of the box's area (in cells) that the target's blob about it covers."""
        fg_mask, _ = self._masks(dx, dy)
        blob = self._target_blob(likelihood, fg_mask, dx, dy)
        w, h = self._size
        return float(np.count_nonzero(blob)) / max(1.0, w * h)

    def _target_blob(
        self, likelihood: FloatArray, fg_mask: BoolArray, dx: float, dy: float
    ) -> BoolArray:
        """The likely cells about (dx, dy); with `connected`, only the connected blob
        that covers most of the box's middle (a likely-coloured object beside the
        target is not part of it)."""
        p = self.params
        likely: BoolArray = (likelihood > p.blob_threshold) & self._region(dx, dy, p.size_extent)
        if not p.connected:
            return likely
        count, labels = cv2.connectedComponents(likely.astype(np.uint8), connectivity=8)
        if count <= 2:
            return likely
        inside = np.bincount(labels[fg_mask & likely], minlength=count)
        inside[0] = 0
        blob: BoolArray = labels == int(np.argmax(inside))
        return blob

    def silhouette(
        self,
        window: npt.NDArray[np.uint8],
        shift_cells: tuple[float, float],
        likelihood: FloatArray | None = None,
    ) -> Silhouette:
        """The silhouette about the position (dx, dy) cells off the window's middle.

        likelihood: the window's `likelihood`, when the caller has it already.
        """
        p = self.params
        if likelihood is None:
            likelihood = self.likelihood(window)
        dx, dy = shift_cells
        fg_mask, bg_mask = self._masks(dx, dy)
        if not fg_mask.any() or not bg_mask.any():
            return Silhouette(0.0, 0.0, None, None)
        contrast = float(likelihood[fg_mask].mean() - likelihood[bg_mask].mean())
        span = p.full_contrast - p.min_contrast
        weight = min(1.0, max(0.0, (contrast - p.min_contrast) / span))
        likely = self._target_blob(likelihood, fg_mask, dx, dy)
        blob = likely & self._region(dx, dy, p.centre_extent)
        offset = None
        # Fewer than a handful of cells cannot place a centre.
        if np.count_nonzero(blob) >= 4:
            ys, xs = np.nonzero(blob)
            h, w = likelihood.shape
            offset = (float(xs.mean()) - w // 2 - dx, float(ys.mean()) - h // 2 - dy)
        ratio = None
        if self._area0 > 0:
            w_cells, h_cells = self._size
            area = float(np.count_nonzero(likely)) / max(1.0, w_cells * h_cells)
            ratio = math.sqrt(max(area, 1e-6) / self._area0)
        return Silhouette(contrast, weight, offset, ratio)

    def update(
        self, window: npt.NDArray[np.uint8], shift_cells: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        """One running update from a window with the target (dx, dy) cells off its middle."""
        masks = self._masks(*shift_cells) if shift_cells != (0.0, 0.0) else None
        fg_mask, bg_mask = masks or (self._fg_mask, self._bg_mask)
        fg, bg = self._histograms(window, fg_mask, bg_mask)
        rate = self.params.learning_rate
        # The target's colours keep a share of the first frame's: a box that has slid
        # part-way off the target would otherwise teach the model its surroundings' colours.
        keep = self.params.first_share
        running = (1.0 - rate) * self._fg + rate * fg
        self._fg = (keep * self._fg0 + (1.0 - keep) * running).astype(np.float32)
        self._bg = (1.0 - rate) * self._bg + rate * bg

    def likelihood(self, window: npt.NDArray[np.uint8]) -> FloatArray:
        """P(target | colour) for each cell of a window, (h, w) float32 in [0, 1]."""
        idx = self._indices(window)
        fg, bg = self._fg[idx], self._bg[idx]
        out: FloatArray = (fg / (fg + bg + 1e-6)).astype(np.float32)
        return out

    def respond(self, window: npt.NDArray[np.uint8]) -> FloatArray:
        """The mean likelihood in a target-sized box about each cell, (h, w) float32."""
        return self.respond_to(self.likelihood(window))

    def respond_to(self, likelihood: FloatArray) -> FloatArray:
        """`respond` from a window's `likelihood` already computed."""
        box: FloatArray = np.asarray(
            cv2.boxFilter(likelihood, -1, self._box, borderType=cv2.BORDER_CONSTANT),
            np.float32,
        )
        return box


def pull_to_silhouette(
    params: ColourParams,
    silhouette: Silhouette | None,
    px_per_cell: float,
    cx: float,
    cy: float,
) -> tuple[float, float, float]:
    """The centre (cx, cy, image pixels) moved toward the silhouette's, and its size change.

    A correlation filter follows texture: on a ball that turns in view (the drone
    circling it) the texture slides across the ball and the box slides with it, and
    the scale search shrinks the box onto the part that still matches. Where the
    colour model separates the target well, its silhouette holds the box on the
    object itself (bench/orbit_tracking.py). px_per_cell: the window's scale. Returns
    (cx, cy, 1.0) without a usable silhouette.
    """
    if silhouette is None or silhouette.weight <= 0 or silhouette.offset_cells is None:
        return cx, cy, 1.0
    k = px_per_cell * params.centre_pull * silhouette.weight
    dx, dy = silhouette.offset_cells
    size_change = 1.0
    if silhouette.size_ratio is not None:
        # One frame's evidence moves the size by a few percent at most.
        ratio = min(max(silhouette.size_ratio, 0.8), 1.25)
        size_change = ratio ** (params.size_pull * silhouette.weight)
    return cx + k * dx, cy + k * dy, size_change
