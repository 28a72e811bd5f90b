"""Scoring a tracker against ground truth, OTB conventions (Wu, Lim, Yang, CVPR 2013).

- success AUC: the mean, over 21 IoU thresholds 0, 0.05, ..., 1, of the fraction of
  scored frames whose IoU with the ground truth is above the threshold;
- precision at 20 px: the fraction of scored frames whose centre error is at most
  20 px, at the resolution the tracker ran at.

The caller leaves out the first frame (the initialisation) and frames without a
ground-truth box; a tracker that reports lost keeps its last box, which is scored.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sketchpilot.geometry import BoxPx

IOU_THRESHOLDS = tuple(i / 20 for i in range(21))


@dataclass(frozen=True, slots=True)
class Score:
    """How well a tracker followed the ground truth over `frames` scored frames."""

    frames: int
    success_auc: float
    precision_20px: float
    mean_iou: float


def centre_error_px(a: BoxPx, b: BoxPx) -> float:
    """Distance between the two boxes' centres, in pixels."""
    return math.hypot(a.cx - b.cx, a.cy - b.cy)


def success_auc(ious: Sequence[float]) -> float:
    """Area under the success curve (21 thresholds); 0 for no frames."""
    if not ious:
        return 0.0
    values = np.asarray(ious, dtype=np.float64)
    return float(np.mean([np.mean(values > t) for t in IOU_THRESHOLDS]))


def score(predicted: Sequence[BoxPx], truth: Sequence[BoxPx], precision_px: float = 20.0) -> Score:
    """Score predicted boxes against ground truth, frame by frame.

    Raises:
        ValueError: the sequences differ in length.
    """
    if len(predicted) != len(truth):
        raise ValueError(f"{len(predicted)} predicted boxes for {len(truth)} ground-truth boxes")
    ious = [p.iou(t) for p, t in zip(predicted, truth, strict=True)]
    errors = [centre_error_px(p, t) for p, t in zip(predicted, truth, strict=True)]
    n = len(ious)
    return Score(
        frames=n,
        success_auc=success_auc(ious),
        precision_20px=float(np.mean([e <= precision_px for e in errors])) if n else 0.0,
        mean_iou=float(np.mean(ious)) if n else 0.0,
    )


def pooled(scores: Sequence[Score]) -> Score:
    """Frame-weighted combination of per-sequence scores."""
    total = sum(s.frames for s in scores)
    if total == 0:
        return Score(0, 0.0, 0.0, 0.0)

    def weighted(name: str) -> float:
        return float(sum(getattr(s, name) * s.frames for s in scores)) / total

    return Score(total, weighted("success_auc"), weighted("precision_20px"), weighted("mean_iou"))
