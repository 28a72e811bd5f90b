"""`Baseline`: what a tracked target's PSR (or colour contrast) usually is, to tell it
from a cover.

A correlation filter's PSR says how clear its peak is, not what made the peak: when the
target goes behind something textured (a post, a tree, a sofa), the cover makes a clear
peak of its own, and a fixed threshold (the paper's 7) keeps saying the target is
there. Measured against the target's own running PSR, the fall shows: the PSR of a
covered target is a small share of what it usually is (bench/tracker.py, `ok-off`;
`sketchpilot.vision.synthetic.CrossingScene`). The same holds for the colour
model's foreground/background contrast under the box where the target's colours stand
out (a black-and-white ball, 0.8; a terracotta vase in front of it, 0.0).

The first frames' PSR is high (the filter has seen only the first frame), so the
checks wait for a warm-up, and the mean starts halfway through it. The mean follows
only the frames the tracker learnt from, and it falls more slowly than it rises: a
cover that slides over the target over many frames lowers the PSR step by step, and
a mean that followed it as fast would never see the fall.
"""

from __future__ import annotations


class Baseline:
    """The running mean of a confidence measure over the frames learnt from.

    warmup_frames: learnt frames before `usual` starts to judge (>= 2).
    rise_rate, fall_rate: how fast the mean follows a PSR above it and below it, in
        (0, 1].

    Raises:
        ValueError: a value outside its range.
    """

    __slots__ = ("_fall", "_learnt", "_mean", "_rise", "_warmup")

    def __init__(self, warmup_frames: int, rise_rate: float, fall_rate: float) -> None:
        if warmup_frames < 2:
            raise ValueError(f"warmup_frames must be >= 2, got {warmup_frames}")
        for name, rate in (("rise_rate", rise_rate), ("fall_rate", fall_rate)):
            if not 0.0 < rate <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {rate}")
        self._warmup = warmup_frames
        self._rise, self._fall = rise_rate, fall_rate
        self._learnt = 0
        self._mean = 0.0

    @property
    def mean(self) -> float:
        """The running mean (0 until halfway through the warm-up)."""
        return self._mean

    def reset(self) -> None:
        """Start over (a new target, or one handed back by a re-detector)."""
        self._learnt = 0
        self._mean = 0.0

    def usual(self, value: float, ratio: float) -> bool:
        """Whether `value` is at least `ratio` times the mean; always, while warming up."""
        if self._learnt <= self._warmup:
            return True
        return value >= ratio * self._mean

    def learnt(self, value: float) -> None:
        """Fold the value on a frame the tracker learnt from into the mean."""
        self._learnt += 1
        n = self._learnt - self._warmup // 2
        if n > 0:
            # The plain average of the frames so far, then a running mean.
            rate = max(1.0 / n, self._rise if value >= self._mean else self._fall)
            self._mean += rate * (value - self._mean)
