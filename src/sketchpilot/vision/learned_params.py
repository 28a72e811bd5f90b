"""The learned tracker's settings (`LearnedParams`; see `sketchpilot.vision.learned`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sketchpilot.vision.mosse import MosseParams
from sketchpilot.vision.siamese import SiameseParams

# The network's search side, px (see LearnedParams.siamese).
SEARCH_PX = 223


@dataclass(frozen=True, slots=True)
class LearnedParams:
    """The learned tracker's settings (see the module docstring).

    siamese: the network's tracking settings; its search is 223 px (14 cells a side)
        where NanoTrack's is 255 (16): a frame costs about a sixth less. Chosen on the
        simulator and the synthetic scenes, not on the real video it is scored on: 207
        px (13 cells) costs a third less but lost the ball so often on the simulator's
        first flight past the vase that the orbit did not end in time.
    mosse: the checking filter's (the paper's learning rate, sigma and PSR window).
    window_cells: the checking filter's window, cells a side.
    padding: the window's side over the box's (geometric mean) side.
    look_bins: the look's levels per colour channel (a histogram of look_bins**3 bins).
    look_rate: how fast the learnt look follows a sure frame's.
    sure_score: the network's score (0-1) at which it is sure.
    agree_share: how far (box sides) the filter's peak may lie from the network's find
        for the two to agree.
    ok_psr: the filter's PSR an ok frame needs (the paper: about 7 when lost).
    ok_similarity: the look's Bhattacharyya coefficient with the first or learnt look
        an ok frame needs.
    jump_share: a find farther than this (box sides) from the box `jump_frames`
        frames before is a jump.
    jump_frames: the frames over which a jump is measured.
    vouch_similarity: what the look must reach again, with the look before the jump
        or the first, for frames after a jump to be ok.
    held_frames: the most frames in a row held (every check passed but the look's)
        before the target counts as lost (30: one to two seconds of video).
    rejoin_psr: the filter's PSR the first ok frame after one that was not needs (and
        until then the filter does not learn): a target sliding behind a post leaves
        the filter's PSR low, and a filter that learnt there would learn the post.
    rejoin_frames: or this many frames in a row that pass every check at ok_psr (a
        filter that lost the target for a moment and sees it again, unlearnt, at a
        PSR under rejoin_psr would otherwise never say ok again).
    coast_frames: the most frames in a row the filter follows the target alone, at
        rejoin_psr (0: the network looks on every frame). 2 (the network on at least
        one frame in three), chosen on the simulator's first flight past the vase
        (16 seeds: 14 over 90 % of the views, as with the network on every frame;
        with 1, seed 0 lost the ball for good) and on cost; on the synthetic crossings
        (seeds 1-30) 1 said ok on the bar less (76 frames against 132; 149 without;
        before the fade check below).
        A filter that learnt on its coasted frames lost the ball behind the vase more
        (60 searches on 8 seeds against 50).
    fade_share, fade_area, fade_similarity, fade_frames: a network frame whose PSR is
        under fade_share of the best of the last fade_frames frames the network was
        asked about, while the box is under fade_area of its area on that frame and
        the look's similarity (as for ok_similarity) is under fade_similarity, teaches
        neither the filter nor the look (fade_share 0 turns the check off). A target
        sliding behind a post fades from the filter as its visible part, and the
        network's box, shrink and the box holds more of the post; a filter that learnt
        those frames learnt the post, and said ok on it once the target was gone. A
        target that turns as it recedes keeps its colours and goes on teaching.
        Chosen on the synthetic crossings (`CrossingScene`: a 24 px disc behind a 50 px
        bar, seeds 1-30, and a 50 px disc behind a 70 px post, seeds 0-30; share
        0.4-0.6 by area 0.75-0.85, then similarity 0.9, 0.95 or 1, all but off): ok
        frames off the target 132 -> 4 and 252 -> 91, 1-2.5 % fewer on it. (0.75 is
        the lowest area tried.) With similarity 1 a disc that turns as it recedes lost
        its ok for good on one seed of five (the filter, untaught, fell behind it).

    Raises:
        ValueError: a value outside its range.
    """

    siamese: SiameseParams = field(default_factory=lambda: SiameseParams(search_px=SEARCH_PX))
    mosse: MosseParams = field(default_factory=MosseParams)
    window_cells: int = 48
    padding: float = 2.0
    look_bins: int = 4
    look_rate: float = 0.05
    sure_score: float = 0.9
    agree_share: float = 0.25
    ok_psr: float = 5.0
    ok_similarity: float = 0.8
    jump_share: float = 1.0
    jump_frames: int = 2
    vouch_similarity: float = 0.85
    held_frames: int = 30
    rejoin_psr: float = 10.0
    rejoin_frames: int = 5
    coast_frames: int = 2
    fade_share: float = 0.5
    fade_area: float = 0.75
    fade_similarity: float = 0.95
    fade_frames: int = 30

    def __post_init__(self) -> None:
        counts = (
            self.window_cells,
            self.look_bins,
            self.jump_frames,
            self.held_frames,
            self.rejoin_frames,
            self.coast_frames,
            self.fade_frames,
        )
        if not all(isinstance(n, int) and not isinstance(n, bool) for n in counts):
            raise ValueError(
                "window_cells, look_bins, jump_frames, held_frames, rejoin_frames, "
                f"coast_frames and fade_frames are counts, got {counts}"
            )
        if (
            self.jump_frames < 1
            or self.rejoin_frames < 1
            or min(self.held_frames, self.coast_frames) < 0
        ):
            raise ValueError(
                "jump_frames and rejoin_frames must be >= 1, held_frames and coast_frames "
                f">= 0, got {self.jump_frames}, {self.rejoin_frames}, {self.held_frames}, "
                f"{self.coast_frames}"
            )
        if self.window_cells < self.mosse.psr_exclude_px + 2 or not 2 <= self.look_bins <= 16:
            raise ValueError(
                "window_cells must leave a sidelobe and look_bins be in [2, 16], "
                f"got {self.window_cells}, {self.look_bins}"
            )
        if not 1.0 <= self.padding <= 8.0:
            raise ValueError(f"padding must be in [1, 8], got {self.padding}")
        if not (self.fade_frames >= 1 and 0.0 <= self.fade_share <= 1.0):
            raise ValueError(
                "fade_frames must be >= 1 and fade_share in [0, 1], "
                f"got {self.fade_frames}, {self.fade_share}"
            )
        if not 0.0 < self.fade_area <= 1.0:
            raise ValueError(f"fade_area must be in (0, 1], got {self.fade_area}")
        if not 0.0 < self.look_rate <= 1.0:
            raise ValueError(f"look_rate must be in (0, 1], got {self.look_rate}")
        if not 0.0 <= self.sure_score <= 1.0:
            raise ValueError(f"sure_score must be in [0, 1], got {self.sure_score}")
        if not (self.agree_share >= 0 and self.jump_share > 0):
            raise ValueError(
                "agree_share must be >= 0 and jump_share > 0, "
                f"got {self.agree_share}, {self.jump_share}"
            )
        for name in ("ok_similarity", "vouch_similarity", "fade_similarity"):
            if not -1.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [-1, 1], got {getattr(self, name)}")
        if not (math.isfinite(self.ok_psr) and math.isfinite(self.rejoin_psr)):
            raise ValueError(
                f"ok_psr and rejoin_psr must be finite, got {self.ok_psr}, {self.rejoin_psr}"
            )
