"""Feature channels for the correlation filters: the paper's grey pixels, and gradients.

Every function takes a resampled window (h, w) float32 of grey values in 0..255 and
the cosine window, and returns (C, h, w) float32 channels, each of mean 0 under the
window and scaled so that the channels' total energy is 1.

`grey_gradient` adds orientation channels in the spirit of HOG (Dalal and Triggs,
CVPR 2005) but per pixel: oriented edge energy for a few unsigned orientations, pooled
over a small neighbourhood and normalised by the local gradient energy, so that they
respond to shape rather than brightness.
"""

from __future__ import annotations

import enum
import math

import cv2
import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float32]


class FeatureKind(enum.Enum):
    """Which channels a tracker correlates."""

    GREY = "grey"
    GREY_GRADIENT = "grey+gradient"


def _unit_energy(channels: FloatArray, window: FloatArray) -> FloatArray:
    x = channels - channels.mean(axis=(1, 2), keepdims=True)
    norms = np.sqrt(np.sum(x * x, axis=(1, 2), keepdims=True))
    x = x / np.maximum(norms, 1e-12)
    out: FloatArray = (x * window[None]).astype(np.float32)
    return out


def grey(patch: FloatArray, window: FloatArray) -> FloatArray:
    """The paper's single channel: log(x + 1), mean 0, norm 1, times the window."""
    return _unit_energy(np.log1p(patch)[None], window)


def orientation_channels(patch: FloatArray, n_bins: int, pool_px: int) -> FloatArray:
    """Oriented edge energy for n_bins unsigned orientations, (n_bins, h, w).

    Channel b is |d patch / d u_b|, the gradient's magnitude along the direction
    u_b = b * pi / n_bins (cosine-tuned orientation bins), pooled over pool_px and
    divided by the local gradient energy.
    """
    gx = cv2.Sobel(patch, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(patch, cv2.CV_32F, 0, 1, ksize=1)
    channels = np.empty((n_bins, *patch.shape), np.float32)
    for b in range(n_bins):
        angle = b * math.pi / n_bins
        edge = np.abs(cv2.addWeighted(gx, math.cos(angle), gy, math.sin(angle), 0.0))
        channels[b] = cv2.blur(edge, (pool_px, pool_px))
    energy = cv2.blur(gx * gx + gy * gy, (2 * pool_px + 1, 2 * pool_px + 1))
    channels /= np.sqrt(energy + 1.0)[None]
    return channels


def grey_gradient(
    patch: FloatArray,
    window: FloatArray,
    n_bins: int = 4,
    pool_px: int = 3,
    gradient_weight: float = 1.0,
) -> FloatArray:
    """The grey channel and n_bins orientation channels, (1 + n_bins, h, w).

    gradient_weight: the orientation channels' total energy relative to the grey
    channel's.
    """
    grey_channel = _unit_energy(np.log1p(patch)[None], window)
    gradients = _unit_energy(orientation_channels(patch, n_bins, pool_px), window)
    gradients *= math.sqrt(gradient_weight / n_bins)
    both = np.concatenate([grey_channel, gradients]) / math.sqrt(1.0 + gradient_weight)
    out: FloatArray = both.astype(np.float32, copy=False)
    return out
