"""The learned tracker: NanoTrack v2 finds the target, a small correlation filter checks.

On real drone video a learned Siamese tracker holds targets that turn, change shape or
walk past look-alikes, where a correlation filter drifts (bench/tracker.py). Here
NanoTrack v2 (`sketchpilot.vision.siamese`, the network run through ONNX Runtime)
finds the target (on every frame but those the filter coasts, below); beside it a
paper-style MOSSE filter on a grey window about the box (`window_cells` a side,
whatever the box's size) gives what the network does not:

- the confidence the rest of sketchpilot reads, a PSR on the paper's scale;
- an honest `ok`. The network's score alone stays high on a patch of background or a
  look-alike that resembles its template, so a frame is ok only when the network is
  sure (`sure_score`), the filter's peak agrees with the network's find
  (`agree_share`), the filter's PSR is not that of a lost target (`ok_psr`), and the
  box still looks like the target (`ok_similarity`: its colours, below, against the
  first look or a slowly learnt one). After a jump (the find more
  than `jump_share` box sides from where the box was `jump_frames` frames before, as
  onto a look-alike: the network's cosine window spreads a jump over two or three
  frames) no frame is ok until the box looks like the target as it did before the
  jump (`vouch_similarity`). A frame that passes every check but the look's is
  `held`: the flight goes on following the box, and the dataset keeps no photo of it;
  for `held_frames` frames in a row at most (then it is a loss, and the flight
  searches), so that the flight does not follow a post the target went behind for
  long.

The look is the box's colours, not its picture: a histogram of the middle of the box
(`look_bins` levels a channel, the square root of each bin's share, so that the dot
product of two looks is their Bhattacharyya coefficient, 1 for the same colours). A
target that turns (a ball's pattern, a person seen from the side) keeps its colours
where its grey picture changes; a post or a look-alike it passes usually has others.
On the crossings of `sketchpilot.vision.synthetic.CrossingScene` (a disc behind a
textured bar, ten random textures) a grey picture let the network's sure find on the
bar's edge pass on three of ten for 60-80 frames; the colours, for 3 frames on one
(where the disc is all but hidden).

The filter and the look learn only where the network is sure, the filter agrees and
the box looks like the target, and not while a jump is unvouched for, so they do not
learn the background or a look-alike; nor while the target fades behind something
(`fade_share`: the PSR falls, the box shrinks to the part still seen and its colours
drift from the target's), so that they do not learn what hides it (a target that turns
as it recedes keeps its colours and goes on teaching). After a frame that was not ok, ok
(and the filter's learning) waits for a clear PSR (`rejoin_psr`) or a few frames in a
row that pass every check (`rejoin_frames`): a target sliding slowly behind a post
leaves the network sure on the post's edge and the filter's PSR low but over `ok_psr`
there, and a filter that learnt on those frames learnt the post.

Between the network's frames the filter coasts: after an ok frame at a clear PSR
(`rejoin_psr`) it follows the target alone for up to `coast_frames` frames (a fifth of
the network's cost each), ok while its PSR stays clear and the box keeps the target's
look; where it does not, the network looks on that same frame. A coasted box keeps
the offset the filter's peak had from the network's last find (a pattern sliding over a
turning ball draws a filter along it) and its size goes on changing as it did. Nothing
learns there: only the network's sure frames teach the filter and the look.

A small target's window is mostly background (at least a pixel a cell); where the
target stands out in one of the frame's channels more than in grey, the filter looks at
that channel (`sketchpilot.vision.contrast`).

The network's search is 223 px (14 cells a side) where NanoTrack's is 255 (16), for a
sixth less time a frame (the model files take any size, `sketchpilot.vision.siamese`).
"""

from __future__ import annotations

import math
from collections import deque

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.contrast import standout_channel
from sketchpilot.vision.image import FramePyramid, box_in_frame, check_frame_size, to_bgr
from sketchpilot.vision.learned_params import SEARCH_PX, LearnedParams
from sketchpilot.vision.mosse import (
    CorrelationFilter,
    gaussian_peak,
    hann_window,
    preprocess,
    psr,
    random_affine,
    warp_about_centre,
)
from sketchpilot.vision.scale import peak_cells
from sketchpilot.vision.siamese import SiameseTracker
from sketchpilot.vision.tracker import TrackResult, check_tracker_args

__all__ = ["SEARCH_PX", "LearnedParams", "LearnedTracker"]

FloatArray = npt.NDArray[np.float32]

# The share of the box's side left out of the look at each side (its corners' background).
_LOOK_MARGIN = 0.15


class LearnedTracker:
    """NanoTrack v2 with a checking correlation filter (see the module docstring).

    Construct with the params and a numpy Generator (for the first filter's warps),
    then `init(frame, box_px)` and `update(frame)`.

    Raises:
        RuntimeError, FileNotFoundError: at `init`, as `sketchpilot.vision.siamese.network`.
    """

    def __init__(self, params: LearnedParams, rng: np.random.Generator) -> None:
        check_tracker_args(params, LearnedParams, rng)
        self.params = params
        self._rng = rng
        self._net: SiameseTracker | None = None
        self._filter = CorrelationFilter(
            gaussian_peak(params.window_cells, params.window_cells, params.mosse.sigma_px),
            params.mosse.epsilon,
        )
        self._window = hann_window(params.window_cells, params.window_cells)
        # The boxes of the last jump_frames frames, oldest first (the last: this box).
        self._recent: deque[BoxPx] = deque(maxlen=params.jump_frames)
        self._frame_shape = (0, 0)
        self._first_look: FloatArray = np.zeros(0, np.float32)
        self._look: FloatArray = self._first_look
        # The look before a jump not yet vouched for (None: none).
        self._vouch: FloatArray | None = None
        # How many frames the network was asked about (its cost, for the benchmarks).
        self.asked = 0
        # How many frames in a row were held (not ok).
        self._held = 0
        self._was_ok = True
        self._steady = 0
        self._psr = 0.0
        self._coasted = 0
        self._bias = (0.0, 0.0)
        # The PSR and the box's area on the last fade_frames frames the network was
        # asked about (see fade_share).
        self._seen: deque[tuple[float, float]] = deque(maxlen=params.fade_frames)
        # The colour channel the filter sees a small target in (None: grey).
        self._channel: int | None = None

    def _padded_cell_px(self, box: BoxPx) -> float:
        """Frame pixels a cell for a window `padding` times the box's side."""
        return self.params.padding * math.sqrt(box.w * box.h) / self.params.window_cells

    def _cell_px(self, box: BoxPx) -> float:
        # At least a pixel a cell: a window of a small target's few pixels blown up
        # gives a smooth response whose peak means little.
        return max(1.0, self._padded_cell_px(box))

    def _filter_window(self, pyramid: FramePyramid, box: BoxPx) -> tuple[float, FloatArray]:
        """The checking filter's window about the box, in grey or in the channel the
        target stands out in (`_channel`): (frame pixels a cell, window)."""
        n = self.params.window_cells
        cell = self._cell_px(box)
        if self._channel is None:
            return cell, pyramid.window(box.cx, box.cy, n, n, cell)
        colour = pyramid.window_u8(box.cx, box.cy, n, n, cell)
        return cell, colour[:, :, self._channel].astype(np.float32)

    def _look_from(self, image: npt.NDArray[np.uint8], box: BoxPx) -> FloatArray:
        """The box's colours (see the module docstring): the middle of the box, where
        the target is (a box's corners hold background)."""
        n = self.params.look_bins
        height, width = image.shape[:2]
        x0 = min(max(int(box.x + _LOOK_MARGIN * box.w), 0), width - 1)
        y0 = min(max(int(box.y + _LOOK_MARGIN * box.h), 0), height - 1)
        x1 = min(max(math.ceil(box.x_max - _LOOK_MARGIN * box.w), x0 + 1), width)
        y1 = min(max(math.ceil(box.y_max - _LOOK_MARGIN * box.h), y0 + 1), height)
        counts = cv2.calcHist([image[y0:y1, x0:x1]], [0, 1, 2], None, [n] * 3, [0, 256] * 3)
        share = np.asarray(counts, np.float32).ravel() / float((x1 - x0) * (y1 - y0))
        return np.asarray(np.sqrt(share), np.float32)

    def _similarity(self, look: FloatArray) -> float:
        return max(float(look @ self._first_look), float(look @ self._look))

    def init(self, image: npt.NDArray[np.uint8], box_px: BoxPx) -> TrackResult:
        """Learn the target from the box on this frame.

        Raises:
            ValueError: a malformed frame or box.
            CommandRejected: the box is not inside the frame.
        """
        bgr = to_bgr(image)
        pyramid = FramePyramid(bgr, local=True)
        box = box_in_frame(box_px, pyramid.width_px, pyramid.height_px)
        m = self.params.mosse
        # At the cell floor the window holds more background than `padding` says: a
        # target that stands out in one channel more than in grey is seen in it.
        floor = self._padded_cell_px(box) < 1.0
        self._channel = standout_channel(bgr, box) if floor else None
        _, raw = self._filter_window(pyramid, box)
        training = []
        for _ in range(m.n_init_warps):
            linear = random_affine(self._rng, m.warp_rotation_rad, m.warp_distortion)
            training.append(preprocess(warp_about_centre(raw, linear), self._window)[None])
        self._filter.fit(training)
        self._net = SiameseTracker(bgr, box, self.params.siamese)
        self._recent.clear()
        self._recent.append(box)
        self._frame_shape = (pyramid.height_px, pyramid.width_px)
        self._first_look = self._look_from(bgr, box)
        self._look = self._first_look.copy()
        self._vouch = None
        self.asked = 0
        self._held = 0
        self._was_ok = True
        self._steady = 0
        self._psr = 0.0
        self._coasted = 0
        self._bias = (0.0, 0.0)
        self._seen.clear()
        return TrackResult(box, m.psr_threshold * 2, True, (box.cx, box.cy))

    def update(self, image: npt.NDArray[np.uint8]) -> TrackResult:
        """Find the target in this frame.

        Raises:
            ValueError: a malformed frame, a frame of another size, or no init first.
        """
        if self._net is None:
            raise ValueError("call init(frame, box) before update(frame)")
        p = self.params
        bgr = to_bgr(image)
        pyramid = FramePyramid(bgr, local=True)
        check_frame_size(pyramid, self._frame_shape)
        last = self._recent[-1]
        if self._was_ok and self._psr >= p.rejoin_psr and self._coasted < p.coast_frames:
            coasted = self._coast(pyramid, bgr, last)
            if coasted is not None:
                return coasted
        self._coasted = 0
        self.asked += 1
        self._net.seat(last)
        found = self._net.search(bgr)
        box, score = found.box_px, found.score
        cell, raw = self._filter_window(pyramid, box)
        # (transformed once: the filter responds to it and may learn it)
        spectrum = self._filter.spectrum(preprocess(raw, self._window)[None])
        response = self._filter.respond_spectrum(spectrum)
        confidence = psr(response, p.mosse.psr_exclude_px)
        shift = peak_cells(response)
        peak = (box.cx + shift[0] * cell, box.cy + shift[1] * cell)
        side = math.sqrt(last.w * last.h)
        look = self._look_from(bgr, box)
        similarity = self._similarity(look)
        before = self._recent[0]
        moved = math.hypot(box.cx - before.cx, box.cy - before.cy)
        if moved > p.jump_share * math.sqrt(before.w * before.h):
            # A jump, perhaps onto a look-alike: no ok until the box looks like the
            # target as it did before the jump.
            self._vouch = self._look if self._vouch is None else self._vouch
        vouch = self._vouch
        if vouch is not None and max(look @ vouch, look @ self._first_look) >= p.vouch_similarity:
            self._vouch = None
        # The network is sure, the filter's peak agrees, the box still looks like the
        # target and no jump waits to be vouched for: the filter and the look learn it
        # here, unless the target fades (below) (a look that learnt whatever the box
        # held would follow a target going behind a post onto the post).
        agree = math.hypot(shift[0], shift[1]) * cell <= p.agree_share * side
        checked = score >= p.sure_score and agree and self._vouch is None
        looks = similarity >= p.ok_similarity
        passes = checked and looks and confidence >= p.ok_psr
        self._steady = self._steady + 1 if passes and not self._was_ok else 0
        rejoins = confidence >= p.rejoin_psr or self._steady >= p.rejoin_frames
        ok = passes and (self._was_ok or rejoins)
        # (after a frame that was not ok, only an ok one teaches: see rejoin_psr; nor
        # does a target fading from the filter behind something: see fade_share)
        fading = self._fading(confidence, box, similarity)
        learn = checked and looks and (ok or self._was_ok) and not fading
        self._was_ok = ok
        # Every check but the look's: the target is held (the flight follows it) but
        # not ok (no photo of it), as a ball turning its pattern away.
        held = checked and confidence >= p.ok_psr and not looks and self._held < p.held_frames
        self._held = self._held + 1 if held else 0
        self._recent.append(box)
        self._psr = confidence
        # (where the filter's peak lies from the network's find: see _coast)
        self._bias = (shift[0] * cell, shift[1] * cell)
        if learn:
            self._filter.update_spectrum(spectrum, p.mosse.learning_rate)
            mixed = self._look + p.look_rate * (look - self._look)
            self._look = np.asarray(mixed / max(float(np.linalg.norm(mixed)), 1e-12), np.float32)
        return TrackResult(box, confidence, ok, peak, held)

    def _fading(self, confidence: float, box: BoxPx, similarity: float) -> bool:
        """Record this network frame's PSR and box area, then say whether the target
        fades from the filter on it (see fade_share): its PSR under fade_share of the
        best of the last fade_frames (this one counts), the box under fade_area of its
        area then, and the look's similarity under fade_similarity."""
        p = self.params
        self._seen.append((confidence, box.w * box.h))
        best_psr, best_area = max(self._seen, key=lambda seen: seen[0])
        return (
            confidence < p.fade_share * best_psr
            and box.w * box.h < p.fade_area * best_area
            and similarity < p.fade_similarity
        )

    def _coast(
        self, pyramid: FramePyramid, bgr: npt.NDArray[np.uint8], last: BoxPx
    ) -> TrackResult | None:
        """The filter alone follows the target this frame (see `coast_frames`), or None
        where it is not sure enough (the network then looks)."""
        p = self.params
        cell, raw = self._filter_window(pyramid, last)
        response = self._filter.respond(preprocess(raw, self._window)[None])
        confidence = psr(response, p.mosse.psr_exclude_px)
        if confidence < p.rejoin_psr:
            return None
        shift = peak_cells(response)
        # The filter's peak lies where it lay from the network's find on the last frame
        # the network was asked (a pattern sliding over a turning ball draws the filter
        # along it); the size goes on changing as it did over the last frame.
        bias_x, bias_y = self._bias
        before = self._recent[-2] if len(self._recent) > 1 else last
        cx, cy = last.cx + shift[0] * cell - bias_x, last.cy + shift[1] * cell - bias_y
        box = BoxPx.from_center(cx, cy, last.w * last.w / before.w, last.h * last.h / before.h)
        height, width = self._frame_shape
        inside = box.inside(width, height)
        if not inside or self._similarity(self._look_from(bgr, box)) < p.ok_similarity:
            return None
        self._coasted += 1
        self._recent.append(box)
        self._psr = confidence
        self._held = 0
        return TrackResult(box, confidence, True, (box.cx, box.cy))
