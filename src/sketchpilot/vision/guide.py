"""The learned guide: NanoTrack v2 leading the correlation filter on mid-size targets.

On real drone video the correlation filter drifts off a mid-size target that turns,
changes shape or walks past look-alikes (a car turning at a night crossing, one of
three walking people, a biker on jumps), where a learned Siamese tracker holds it
(bench/tracker.py: NanoTrack v2 0.67-0.73 success AUC on those, the filter
0.17-0.46). The network costs about twice a filter frame, so it is asked every
`every_frames` frames while the filter is sure, and every `doubt_every` frames while
it is not; each time a sure filter and the network agree (a find it is very sure of,
`far_score`, overlapping the filter's box by `agree_iou`) the wait until the next ask
grows by a frame, up to `max_every_frames`, and anything else brings it back.

Its find, when the network is sure, sets the box's size; it moves the box
too when it lies away from the filter's peak and either the network is surer still
(`far_score`) or the filter was not sure. In between, the filter follows the target
from frame to frame and the box keeps the size the network last gave it (the
filter's scale search shrinks a turning car onto the part that still matches).

Below `min_side_px` the network's template is mostly background (it hands a distant
car over to the next one), so small targets stay with the filter alone.

When the network's find is not taken, the network is seated again on the filter's box
if the filter is sure (it searches about that box next time); if neither is sure it
is left to follow whatever it last found: a filter that lost the target would seat
it on the background. The tracker's `ok` stays its own: a box moved away from the
filter's peak is ok only where it looks like the target, and after a move that did not
the tracker reports no ok until the box looks like the target again as it did before
the move (the filter learns the find, so its own checks would pass on a background
patch the network was sure of; `sketchpilot.vision.default`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.redetect import Detection, NanoRedetector


@dataclass(frozen=True, slots=True)
class GuideParams:
    """When the learned guide is asked and what it must reach.

    every_frames: ask it every this many frames while the filter is sure (1: every
        frame), after a disagreement.
    max_every_frames: the longest wait (frames) while a sure filter and the network
        keep agreeing (each agreeing ask lengthens it by one from `every_frames`).
    agree_iou: the overlap (intersection over union) of a find with the filter's box
        at which they agree (the find's score must also reach `far_score`).
    doubt_every: ask it every this many frames while the filter is not sure.
    min_side_px: ask it only for a box at least this long a side (frame pixels).
    score: the network's score (0-1) a find must reach to be used at all.
    far_score: the score a find away from a sure filter's peak must reach to move
        the box there (on the benchmark the network's right finds score 0.97-0.99,
        and a walker beside the target about 0.8).
    relearn_rate: the filter's learning rate on the frame the guide moved the box
        (higher than tracking's: a filter that drifted must learn the target where
        the guide found it, not where it had drifted to).
    near_share: a find whose centre is within this share of the box's mean side of
        the filter's sets only the box's size (the filter's peak is sub-pixel, the
        network's box whole pixels); a farther one sets its centre too.
    vouch_similarity: after a move to a find that did not look like the target, what
        the box's appearance must reach again (normalised correlation with the target's
        first look, or its look before the move) before the tracker says ok (on the
        synthetic crossings a box shrunk onto the textured bar reaches 0.6, the disc
        0.8).

    Raises:
        ValueError: a value outside its range.
    """

    every_frames: int = 2
    max_every_frames: int = 3
    agree_iou: float = 0.8
    doubt_every: int = 2
    min_side_px: float = 16.0
    score: float = 0.8
    relearn_rate: float = 0.5
    near_share: float = 0.3
    far_score: float = 0.95
    vouch_similarity: float = 0.7

    def __post_init__(self) -> None:
        counts = (self.every_frames, self.max_every_frames, self.doubt_every)
        if not all(isinstance(n, int) and not isinstance(n, bool) for n in counts):
            raise ValueError(
                f"every_frames, max_every_frames and doubt_every are frame counts, got {counts}"
            )
        if self.every_frames < 1 or self.doubt_every < 1:
            raise ValueError(
                "every_frames and doubt_every must be >= 1, "
                f"got {self.every_frames}, {self.doubt_every}"
            )
        if self.max_every_frames < self.every_frames:
            raise ValueError(
                "max_every_frames must be >= every_frames, "
                f"got {self.max_every_frames} < {self.every_frames}"
            )
        if not self.min_side_px >= 0:
            raise ValueError(f"min_side_px must be >= 0, got {self.min_side_px}")
        if not 0.0 <= self.score <= self.far_score <= 1.0:
            raise ValueError(
                f"need 0 <= score <= far_score <= 1, got {self.score}, {self.far_score}"
            )
        if not 0.0 <= self.agree_iou <= 1.0:
            raise ValueError(f"agree_iou must be in [0, 1], got {self.agree_iou}")
        if not -1.0 <= self.vouch_similarity <= 1.0:
            raise ValueError(f"vouch_similarity must be in [-1, 1], got {self.vouch_similarity}")
        if not 0.0 <= self.near_share <= 1.0:
            raise ValueError(f"near_share must be in [0, 1], got {self.near_share}")
        if not 0.0 < self.relearn_rate <= 1.0:
            raise ValueError(f"relearn_rate must be in (0, 1], got {self.relearn_rate}")


class Guide:
    """NanoTrack v2 asked now and then where the target is (see the module docstring).

    params: when to ask and what to trust; first_image: the BGR frame the target was
    selected on; first_box: the target's box on it.

    Raises:
        RuntimeError, FileNotFoundError: as `sketchpilot.vision.redetect.create_nano`.
    """

    __slots__ = ("_every", "_nano", "_since", "asked", "leads", "params")

    def __init__(
        self, params: GuideParams, first_image: npt.NDArray[np.uint8], first_box: BoxPx
    ) -> None:
        self.params = params
        self._nano = NanoRedetector(first_image, first_box)
        self._since = 0
        # The wait between asks while the filter is sure (grows while they agree).
        self._every = params.every_frames
        # How many frames the network was asked about (its cost, for the benchmarks).
        self.asked = 0
        # Whether the box's size is the guide's (the filter then follows only its
        # centre); the tracker sets it when it takes a find.
        self.leads = False

    def near(self, found: BoxPx, box: BoxPx) -> bool:
        """Whether the find `found` is near enough the filter's `box` to keep its centre."""
        reach = self.params.near_share * 0.5 * (box.w + box.h)
        return math.hypot(found.cx - box.cx, found.cy - box.cy) <= reach

    def refused(self, box: BoxPx, sure: bool) -> None:
        """The tracker did not take the last find: seat the guide on `box` if `sure`."""
        if sure:
            self._nano.seat(box)

    def look(self, image: npt.NDArray[np.uint8], box: BoxPx, sure: bool) -> Detection | None:
        """The network's find on this frame, if it is due and sure; call once a frame.

        image: the BGR frame; box: the filter's box on it; sure: whether the filter
        is (its ok). A find not taken must be handed back through `refused`.
        """
        p = self.params
        if max(box.w, box.h) < p.min_side_px:
            self.leads = False
            return None
        self._since += 1
        if self._since < (self._every if sure else p.doubt_every):
            return None
        self._since = 0
        self.asked += 1
        found = self._nano.search(image)
        if found is None or found.score < p.score:
            self._every = p.every_frames
            self.refused(box, sure)
            return None
        # Both agree: the filter alone is likely right for a while longer.
        agree = sure and found.score >= p.far_score and found.box_px.iou(box) >= p.agree_iou
        self._every = min(self._every + 1, p.max_every_frames) if agree else p.every_frames
        return found
