"""The colour channel a small target stands out in, for a grey correlation filter.

A correlation filter on a grey window finds the target by its grey picture. The learned
tracker's checking filter keeps at least a pixel a cell, so a small target's window is
mostly background (an 8 px box in a 48 px window), and a target whose colour differs
from its surroundings more than its brightness does (a red ball on green grass: about
the same grey) is all but lost in it. On synthetic 8 px discs the filter's PSR stayed
about 4 on three seeds of six: the network held the disc, but no frame was ok and the
network ran on every frame. One of the frame's own channels (blue, green or red) often
shows such a target clearly; `standout_channel` picks it, and the filter then looks at
that channel alone.

How clearly a channel shows the target is its contrast: how far the mean of the box's
middle lies from the mean of a ring about the box, over the ring's spread (a textured
target on a background of the same colours has little in any channel; there, and
wherever no channel is clearly better, grey stays).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx

# A channel must show the target this many times as clearly as grey to be chosen, and
# clearly: its middle at least CLEAR_CONTRAST of the ring's spreads from the ring.
CHANNEL_MARGIN = 1.5
CLEAR_CONTRAST = 1.0
# The box's middle (its side's share) and the ring's inner and outer sides (box sides).
_MIDDLE = 0.7
_RING = (1.2, 3.0)
# OpenCV's grey from BGR (cv2.COLOR_BGR2GRAY).
_GREY = np.array([0.114, 0.587, 0.299])


def _square(box: BoxPx, share: float, width: int, height: int) -> tuple[int, int, int, int]:
    """The box scaled by `share` about its centre, clipped to the frame: x0, y0, x1, y1."""
    half_w, half_h = share * box.w / 2.0, share * box.h / 2.0
    x0 = min(max(int(box.cx - half_w), 0), width)
    y0 = min(max(int(box.cy - half_h), 0), height)
    x1 = min(max(int(box.cx + half_w) + 1, x0), width)
    y1 = min(max(int(box.cy + half_h) + 1, y0), height)
    return x0, y0, x1, y1


def channel_contrasts(bgr: npt.NDArray[np.uint8], box: BoxPx) -> dict[str, float]:
    """Each of grey, blue, green and red's contrast for the box (see the module
    docstring); empty where the box's middle or the ring about it holds no pixel."""
    height, width = bgr.shape[:2]
    x0, y0, x1, y1 = _square(box, _MIDDLE, width, height)
    middle = bgr[y0:y1, x0:x1].reshape(-1, 3).astype(np.float64)
    a0, b0, a1, b1 = _square(box, _RING[1], width, height)
    around = bgr[b0:b1, a0:a1].astype(np.float64)
    inside = np.zeros(around.shape[:2], bool)
    c0, d0, c1, d1 = _square(box, _RING[0], width, height)
    inside[d0 - b0 : d1 - b0, c0 - a0 : c1 - a0] = True
    ring = around[~inside]
    if len(middle) == 0 or len(ring) < 2:
        return {}
    projections = {"grey": _GREY, "blue": np.eye(3)[0], "green": np.eye(3)[1], "red": np.eye(3)[2]}
    contrasts = {}
    for name, weights in projections.items():
        values = ring @ weights
        spread = max(float(values.std()), 1.0)
        contrasts[name] = abs(float((middle @ weights).mean()) - float(values.mean())) / spread
    return contrasts


def standout_channel(bgr: npt.NDArray[np.uint8], box: BoxPx) -> int | None:
    """The channel (0 blue, 1 green, 2 red) that shows the box's target clearly and at
    least `CHANNEL_MARGIN` times as clearly as grey does, the clearest of them; None
    where none does (grey then stays)."""
    contrasts = channel_contrasts(bgr, box)
    if not contrasts:
        return None
    grey = contrasts.pop("grey")
    best = max(contrasts, key=lambda name: contrasts[name])
    if contrasts[best] < max(CHANNEL_MARGIN * grey, CLEAR_CONTRAST):
        return None
    return ("blue", "green", "red").index(best)
