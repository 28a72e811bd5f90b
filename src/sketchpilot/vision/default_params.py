"""The filter tracker's settings (`DefaultParams`), the filter and aspect settings it
starts from (`DEFAULT_MOSSE`, `DEFAULT_ASPECT`), and where its search looks while lost
(`ring_centres`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sketchpilot.vision.baseline import Baseline
from sketchpilot.vision.colour import ColourParams
from sketchpilot.vision.features import FeatureKind
from sketchpilot.vision.mosse import MosseParams
from sketchpilot.vision.scale import ScaleParams

# The paper's filter with two measured changes: a slower learning rate (0.05, not
# 0.125) and a sharper desired output (sigma 1 cell, not 2 px). On real drone video the
# paper's rate lets the filter learn a walking person's shadow within a few dozen
# frames and slide onto it; both changes roughly doubled success AUC there
# (bench/tracker.py) and cost nothing on the synthetic sequences.
DEFAULT_MOSSE = MosseParams(learning_rate=0.05, sigma_px=1.0)


# The aspect search: 5 stretches 3 % apart, between half and twice the first box's
# width-to-height ratio (bench/tracker.py: cars turning at a crossing, a biker).
DEFAULT_ASPECT = ScaleParams(
    n_scales=5, scale_step=1.03, learning_rate=0.025, min_factor=0.5, max_factor=2.0
)


@dataclass(frozen=True, slots=True)
class DefaultParams:
    """The filter tracker's settings (`sketchpilot.vision.default`).

    mosse: the filter's own settings (`DEFAULT_MOSSE`: the paper's, but for the
        learning rate and the output's sigma).
    padding: window side / box side (2.0, as the tracker notes measured).
    min_window_px: the smallest window side in image pixels (64).
    max_cells: the filter's largest side; larger windows are resampled down to it.
    cells_per_side: where > 0, the filter's side is at most this many cells per pixel
        of the box's longer side (and at least 16), so that a box under 16 px costs
        less than a large one (4: a 10 px box's 64 px window in 40 cells; on the
        benchmark as accurate, and better on UAVDT S0601's distant car, 0.783 against
        0.673 in sample, bench/tracker_loo.py); 0: max_cells whatever the box.
    appearance_cells: the area the appearance model is resampled to.
    min_similarity: below this normalised correlation between the target's window
        and its appearance model, the frame is not trusted whatever its PSR.
    appearance_rate: how fast the appearance model follows the target.
    reacquire_psr, reacquire_similarity: what a window found while searching must
        reach to re-acquire the target: stricter than the checks while tracking, since
        a search looks at many windows and one of them may match by chance.
    search_rings: how many rings of windows the search widens to before it starts
        over from the nearest ring.
    search_step: the distance between rings, in window sides.
    ring_windows: how many of a ring's 8 windows one lost frame looks at (8, 4, 2 or
        1; 4: the same AUC on every real sequence as 8, at 0.6 of a lost frame's cost);
        the rest are looked at on the next frames.
    scale: the scale search's settings.
    features: which channels the filter correlates (grey, or grey and gradients).
    n_orientations, pool_px, gradient_weight: the gradient channels: how many
        orientations, the pooling neighbourhood in cells, their share of the energy.
    aspect: the aspect search's settings (`DEFAULT_ASPECT`), or None for a box that
        keeps the first box's width-to-height ratio.
    colour: the colour model's settings (merge_factor 0 turns it off).
    redetect: while lost, ask the learned re-detector (NanoTrack v2,
        `sketchpilot.vision.siamese`) where the target is; off by default, since on
        the benchmark's real video it did not pay for its cost (bench/tracker_loo.py).
    redetect_after, redetect_every: the first try after this many lost frames, then
        one try every this many frames.
    redetect_score: the network's score (0-1) a find must reach.
    redetect_min_side_px: the re-detector is asked only for a box at least this long
        a side (16): on a smaller one its template is mostly background, and on the
        benchmark it handed a distant car over to another one (UAVDT S0601).
    handover_similarity: what the appearance at the find must reach (normalised
        correlation with the target's appearance model) before the filter takes over
        there: as strict as re-acquisition by the ring search.

    The PSR against its own running mean (bench/tracker.py's `ok-off` count, and the
    target passing behind a post in `sketchpilot.vision.synthetic.CrossingScene`): a
    textured cover gives a clear peak of its own, so a fixed PSR threshold keeps
    saying ok on it, and a filter that goes on learning learns the cover.
    ok_psr_ratio: below this share of the running mean the frame is not ok (nor is
        a find by the search).
    learn_psr_ratio: below this share the box follows the peak but nothing learns
        (the filter, the scale and aspect searches, the colour and appearance
        models), and the box keeps its size: what shows of a target going behind
        something shrinks. A clear colour silhouette under the box, or a find the
        re-detector hands over, counts as usual.
    psr_warmup_frames: frames tracked before either check starts; the mean starts
        halfway through (the first frames' PSR is high: the filter knows only the
        first frame).
    psr_rise_rate, psr_fall_rate: how fast the mean follows a PSR above it and below
        it (learnt frames only); it falls slowly so that a cover sliding over the
        target over many frames does not drag the mean down with it.
    ok_contrast_ratio, learn_contrast_ratio: the same two checks on the colour
        silhouette's contrast against its running mean (same warm-up and rates),
        where the target's colours stand out (a mean at least the colour model's
        min_contrast): a vase in front of a black-and-white ball has none of its
        colours, though its texture may make a PSR peak.
    """

    mosse: MosseParams = field(default_factory=lambda: DEFAULT_MOSSE)
    padding: float = 2.0
    min_window_px: float = 64.0
    max_cells: int = 64
    cells_per_side: float = 4.0
    appearance_cells: int = 256
    min_similarity: float = 0.3
    appearance_rate: float = 0.05
    reacquire_psr: float = 12.0
    reacquire_similarity: float = 0.6
    search_rings: int = 3
    search_step: float = 0.5
    ring_windows: int = 4
    scale: ScaleParams = field(default_factory=ScaleParams)
    aspect: ScaleParams | None = field(default_factory=lambda: DEFAULT_ASPECT)
    features: FeatureKind = FeatureKind.GREY_GRADIENT
    n_orientations: int = 3
    pool_px: int = 3
    gradient_weight: float = 1.0
    colour: ColourParams = field(default_factory=ColourParams)
    redetect: bool = False
    redetect_after: int = 1
    redetect_every: int = 2
    redetect_score: float = 0.8
    redetect_min_side_px: float = 16.0
    handover_similarity: float = 0.6
    ok_psr_ratio: float = 0.2
    learn_psr_ratio: float = 0.35
    psr_warmup_frames: int = 20
    psr_rise_rate: float = 0.05
    psr_fall_rate: float = 0.01
    ok_contrast_ratio: float = 0.5
    learn_contrast_ratio: float = 0.6

    def __post_init__(self) -> None:
        if not isinstance(self.mosse, MosseParams):
            raise ValueError(f"mosse must be MosseParams, got {type(self.mosse).__name__}")
        if not isinstance(self.scale, ScaleParams):
            raise ValueError(f"scale must be ScaleParams, got {type(self.scale).__name__}")
        if self.aspect is not None and not isinstance(self.aspect, ScaleParams):
            raise ValueError(f"aspect must be ScaleParams or None, got {self.aspect!r}")
        if not 1.0 <= self.padding <= 6.0:
            raise ValueError(f"padding must be in [1, 6], got {self.padding}")
        if not self.min_window_px >= 16:
            raise ValueError(f"min_window_px must be >= 16, got {self.min_window_px}")
        if not 16 <= self.max_cells <= 512:
            raise ValueError(f"max_cells must be in [16, 512], got {self.max_cells}")
        if not (self.cells_per_side == 0 or 1 <= self.cells_per_side < math.inf):
            raise ValueError(f"cells_per_side must be 0 or >= 1, got {self.cells_per_side}")
        if self.appearance_cells < 16:
            raise ValueError(f"appearance_cells must be >= 16, got {self.appearance_cells}")
        if not -1.0 <= self.min_similarity < 1.0:
            raise ValueError(f"min_similarity must be in [-1, 1), got {self.min_similarity}")
        if not 0.0 <= self.appearance_rate <= 1.0:
            raise ValueError(f"appearance_rate must be in [0, 1], got {self.appearance_rate}")
        if not self.reacquire_psr >= 0:
            raise ValueError(f"reacquire_psr must be >= 0, got {self.reacquire_psr}")
        if not -1.0 <= self.reacquire_similarity < 1.0:
            raise ValueError(
                f"reacquire_similarity must be in [-1, 1), got {self.reacquire_similarity}"
            )
        if self.search_rings < 0:
            raise ValueError(f"search_rings must be >= 0, got {self.search_rings}")
        if not isinstance(self.colour, ColourParams):
            raise ValueError(f"colour must be ColourParams, got {type(self.colour).__name__}")
        if not isinstance(self.features, FeatureKind):
            raise ValueError(f"features must be a FeatureKind, got {self.features!r}")
        if not 2 <= self.n_orientations <= 18:
            raise ValueError(f"n_orientations must be in [2, 18], got {self.n_orientations}")
        if not 1 <= self.pool_px <= 9:
            raise ValueError(f"pool_px must be in [1, 9], got {self.pool_px}")
        if not self.gradient_weight > 0:
            raise ValueError(f"gradient_weight must be > 0, got {self.gradient_weight}")
        if self.ring_windows not in (1, 2, 4, 8):
            raise ValueError(f"ring_windows must be 1, 2, 4 or 8, got {self.ring_windows}")
        if not 0.0 < self.search_step <= 2.0:
            raise ValueError(f"search_step must be in (0, 2], got {self.search_step}")
        if self.redetect_after < 1 or self.redetect_every < 1:
            raise ValueError(
                "redetect_after and redetect_every must be >= 1, "
                f"got {self.redetect_after}, {self.redetect_every}"
            )
        if not self.redetect_min_side_px >= 0:
            raise ValueError(f"redetect_min_side_px must be >= 0, got {self.redetect_min_side_px}")
        if not 0.0 <= self.redetect_score <= 1.0:
            raise ValueError(f"redetect_score must be in [0, 1], got {self.redetect_score}")
        for what in ("psr", "contrast"):
            ok, learn = getattr(self, f"ok_{what}_ratio"), getattr(self, f"learn_{what}_ratio")
            if not 0.0 <= ok <= learn <= 1.0:
                raise ValueError(
                    f"need 0 <= ok_{what}_ratio <= learn_{what}_ratio <= 1, got {ok}, {learn}"
                )
        # The baseline checks its own settings.
        Baseline(self.psr_warmup_frames, self.psr_rise_rate, self.psr_fall_rate)
        if not -1.0 <= self.handover_similarity < 1.0:
            raise ValueError(
                f"handover_similarity must be in [-1, 1), got {self.handover_similarity}"
            )


def ring_centres(
    params: DefaultParams,
    centre_px: tuple[float, float],
    step_px: tuple[float, float],
    lost_frames: int,
    frame_shape: tuple[int, int],
) -> list[tuple[float, float]]:
    """Where a lost frame looks: the last position and part of one ring around it.

    Each frame looks at `ring_windows` of a ring's 8 windows (evenly spread), the next
    frames at the rest, then the next ring out: a lost frame costs at most
    1 + ring_windows windows. centre_px: the last position; step_px: the distance
    between rings (x, y); lost_frames: frames lost so far, this one included (>= 1);
    frame_shape: (height, width) in pixels, outside which no window is centred.
    """
    cx0, cy0 = centre_px
    centres = [(cx0, cy0)]
    if params.search_rings == 0:
        return centres
    parts = 8 // params.ring_windows
    turn = lost_frames - 1
    ring = 1 + (turn // parts) % params.search_rings
    for i in range(turn % parts, 8, parts):
        angle = i * math.pi / 4
        cx = cx0 + step_px[0] * ring * round(math.cos(angle), 6)
        cy = cy0 + step_px[1] * ring * round(math.sin(angle), 6)
        if 0 <= cx <= frame_shape[1] and 0 <= cy <= frame_shape[0]:
            centres.append((cx, cy))
    return centres
