"""The filter tracker: MOSSE with the improvements that measurement on drone video asks for.

`--tracker filter` (the default before the learned tracker, `sketchpilot.vision.learned`).

Built on the paper's filter (`sketchpilot.vision.mosse`), it changes what decides
accuracy on real drone video (measured with `bench/tracker.py`):

- a search window larger than the box (`padding` times its size, at least
  `min_window_px` a side), resampled to at most `max_cells` a side so that the cost
  per frame does not grow with the box;
- grey plus oriented-gradient channels (`sketchpilot.vision.features`), and a colour
  histogram model merged into the response (`sketchpilot.vision.colour`);
- a slower learning rate and a sharper desired output than the paper's (see
  `DEFAULT_MOSSE`);
- a sub-pixel peak (a parabola through the peak and its neighbours);
- scale estimation by a small multi-scale search, and an aspect search that follows a
  target turning in view (`sketchpilot.vision.scale`);
- a failure check that does not trust a high PSR alone: the target's window must also
  still look like the target (normalised correlation with its appearance model);
- re-acquisition after a loss: while lost it searches rings of windows around the last
  position, wider frame by frame, until a window passes stricter checks; optionally
  (`redetect`) a learned re-detector looks for it too and hands a sure find back to
  the filter (the learned tracker, `sketchpilot.vision.learned`, leads with it instead).

The PSR it reports is the correlation filter's alone, on the paper's scale (11 x 11
window excluded), so thresholds written for the paper's tracker read the same here.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.baseline import Baseline
from sketchpilot.vision.colour import ColourModel, Silhouette, pull_to_silhouette
from sketchpilot.vision.default_params import (
    DEFAULT_ASPECT,
    DEFAULT_MOSSE,
    DefaultParams,
    ring_centres,
)
from sketchpilot.vision.features import FeatureKind, grey, grey_gradient
from sketchpilot.vision.image import (
    box_in_frame,
    check_frame_size,
    grey_float,
    to_bgr,
)
from sketchpilot.vision.mosse import (
    CorrelationFilter,
    gaussian_peak,
    hann_window,
    psr,
    random_affine,
    warp_about_centre,
)
from sketchpilot.vision.scale import ScaleSearch, peak_cells
from sketchpilot.vision.siamese import SiameseTracker
from sketchpilot.vision.tracker import TrackResult, check_tracker_args
from sketchpilot.vision.views import Candidate, Views, unit

__all__ = ["DEFAULT_ASPECT", "DEFAULT_MOSSE", "DefaultParams", "DefaultTracker"]

FloatArray = npt.NDArray[np.float32]


class DefaultTracker:
    """The improved MOSSE tracker (see the module docstring).

    Construct with the params and a numpy Generator (for the initial warps), then
    `init(frame, box_px)` and `update(frame)`. A box partly outside the first frame is
    clipped to it; windows may hang over the frame's edge (the edge pixels repeat).
    """

    def __init__(self, params: DefaultParams, rng: np.random.Generator) -> None:
        check_tracker_args(params, DefaultParams, rng)
        self.params = params
        self._rng = rng
        self._started = False
        self._frame_shape = (0, 0)
        # Target state: centre, size at factor 1, current factor.
        self._cx = self._cy = 0.0
        self._base_w = self._base_h = 1.0
        self._factor = 1.0
        self._stretch = 1.0
        self._win_w = self._win_h = 1.0
        self._cells_w = self._cells_h = 1
        self._app_w = self._app_h = 1
        self._lost_frames = 0
        self._filter: CorrelationFilter | None = None
        self._scale: ScaleSearch | None = None
        self._aspect: ScaleSearch | None = None
        self._colour: ColourModel | None = None
        self._window = np.ones((1, 1), np.float32)
        self._template0 = np.zeros(1, np.float32)
        self._template = np.zeros(1, np.float32)
        # The learned re-detector (`redetect`): NanoTrack v2 on the first frame's template.
        self._redetector: SiameseTracker | None = None
        self._seated = False
        self._baseline = Baseline(
            params.psr_warmup_frames, params.psr_rise_rate, params.psr_fall_rate
        )
        # The colour silhouette's contrast, the same way.
        self._contrast = Baseline(
            params.psr_warmup_frames, params.psr_rise_rate, params.psr_fall_rate
        )

    # -- geometry ---------------------------------------------------------------

    @property
    def box_px(self) -> BoxPx:
        """The current (or last good) box."""
        w, h = self._base_w * self._factor, self._base_h * self._factor
        return BoxPx.from_center(self._cx, self._cy, w * self._stretch, h / self._stretch)

    @property
    def window_cells(self) -> tuple[int, int]:
        """The filter's window in cells (width, height): a frame's cost grows with it."""
        return self._cells_w, self._cells_h

    def _px_per_cell(self) -> float:
        return self._win_w * self._factor / self._cells_w

    # -- features ---------------------------------------------------------------

    def _patch(self, views: Views, cx: float, cy: float) -> FloatArray:
        k = self._px_per_cell()
        return views.grey.window(cx, cy, self._cells_w, self._cells_h, k)

    def _pixels(self, views: Views, cx: float, cy: float) -> npt.NDArray[np.uint8]:
        k = self._px_per_cell()
        return views.colour.window_u8(cx, cy, self._cells_w, self._cells_h, k)

    def _channels(self, patch: FloatArray) -> FloatArray:
        p = self.params
        if p.features is FeatureKind.GREY:
            return grey(patch, self._window)
        return grey_gradient(patch, self._window, p.n_orientations, p.pool_px, p.gradient_weight)

    def _appearance(self, views: Views, cx: float, cy: float) -> FloatArray:
        k = self._base_w * self._factor / self._app_w
        return unit(views.grey.window(cx, cy, self._app_w, self._app_h, k))

    def _similarity(self, views: Views, cx: float, cy: float) -> float:
        v = self._appearance(views, cx, cy)
        return max(float(np.dot(v, self._template0)), float(np.dot(v, self._template)))

    # -- lifecycle --------------------------------------------------------------

    def _views(self, image: npt.NDArray[np.uint8]) -> Views:
        views = Views(image, self.params.colour.merge_factor > 0)
        if self._started:
            check_frame_size(views.grey, self._frame_shape)
        return views

    def init(self, image: npt.NDArray[np.uint8], box_px: BoxPx) -> TrackResult:
        """Learn the target from the box on this frame.

        Raises:
            ValueError: a malformed frame or box.
            CommandRejected: the box is not inside the frame.
        """
        self._started = False
        views = self._views(image)
        box = box_in_frame(box_px, views.grey.width_px, views.grey.height_px)
        p = self.params
        m = p.mosse
        self._cx, self._cy = box.cx, box.cy
        self._base_w, self._base_h, self._factor = box.w, box.h, 1.0
        self._win_w = max(p.min_window_px, p.padding * box.w)
        self._win_h = max(p.min_window_px, p.padding * box.h)
        cells = p.max_cells
        if p.cells_per_side > 0:
            cells = min(cells, round(p.cells_per_side * max(box.w, box.h)))
        shrink = min(1.0, cells / max(self._win_w, self._win_h))
        # Even sides keep the window's middle pixel, where g peaks, well defined.
        self._cells_w = max(16, 2 * round(self._win_w * shrink / 2))
        self._cells_h = max(16, 2 * round(self._win_h * shrink / 2))
        app_shrink = min(1.0, math.sqrt(p.appearance_cells / (box.w * box.h)))
        self._app_w = max(4, round(box.w * app_shrink))
        self._app_h = max(4, round(box.h * app_shrink))
        self._window = hann_window(self._cells_h, self._cells_w)
        target = gaussian_peak(self._cells_h, self._cells_w, m.sigma_px)
        self._filter = CorrelationFilter(target, m.epsilon)
        raw = self._patch(views, self._cx, self._cy)
        training = [self._channels(raw)]
        for _ in range(m.n_init_warps):
            linear = random_affine(self._rng, m.warp_rotation_rad, m.warp_distortion)
            training.append(self._channels(warp_about_centre(raw, linear)))
        self._filter.fit(training)
        self._scale = ScaleSearch(p.scale, box.w, box.h)
        self._scale.fit(views.grey, self._cx, self._cy, box.w, box.h)
        self._stretch = 1.0
        self._aspect = None
        if p.aspect is not None:
            self._aspect = ScaleSearch(p.aspect, box.w, box.h, aspect=True)
            self._aspect.fit(views.grey, self._cx, self._cy, box.w, box.h)
        self._colour = None
        if p.colour.merge_factor > 0:
            k = self._px_per_cell()
            self._colour = ColourModel(
                p.colour, (self._cells_h, self._cells_w), box.w / k, box.h / k
            )
            self._colour.fit(self._pixels(views, self._cx, self._cy))
        self._template0 = self._appearance(views, self._cx, self._cy)
        self._template = self._template0.copy()
        self._lost_frames = 0
        self._redetector = SiameseTracker(to_bgr(image), box) if p.redetect else None
        self._seated = False
        self._baseline.reset()
        self._contrast.reset()
        self._frame_shape = (views.grey.height_px, views.grey.width_px)
        self._started = True
        response = self._filter.respond(self._channels(raw))
        return TrackResult(self.box_px, psr(response, m.psr_exclude_px), True, (box.cx, box.cy))

    def _locate(self, views: Views, cx: float, cy: float) -> Candidate:
        """The response's sub-pixel peak for a window centred on (cx, cy)."""
        assert self._filter is not None
        k = self._px_per_cell()
        # One cut serves the grey features and the colour model alike.
        pixels = views.grey.window_u8(cx, cy, self._cells_w, self._cells_h, k)
        features = self._channels(grey_float(pixels))
        response = self._filter.respond(features)
        # The PSR is the correlation filter's alone, on the paper's scale.
        confidence = psr(response, self.params.mosse.psr_exclude_px)
        likelihood = None
        if self._colour is not None:
            alpha = self.params.colour.merge_factor
            likelihood = self._colour.likelihood(pixels)
            colour = self._colour.respond_to(likelihood)
            response = (1.0 - alpha) * response + alpha * colour
        sx, sy = peak_cells(response)
        px, py = cx + sx * k, cy + sy * k
        similarity = self._similarity(views, px, py)
        return Candidate(px, py, confidence, similarity, features, pixels, (sx, sy), likelihood)

    def _search_centres(self) -> list[tuple[float, float]]:
        """Where to look while lost (`ring_centres` about the last position)."""
        p = self.params
        step_px = (
            p.search_step * self._win_w * self._factor,
            p.search_step * self._win_h * self._factor,
        )
        return ring_centres(p, (self._cx, self._cy), step_px, self._lost_frames, self._frame_shape)

    def _set_box(self, box: BoxPx) -> None:
        """Take this box's centre, size and aspect (within the scale and aspect bounds)."""
        p = self.params
        self._cx, self._cy = box.cx, box.cy
        factor = math.sqrt(box.w * box.h / (self._base_w * self._base_h))
        self._factor = float(np.clip(factor, p.scale.min_factor, p.scale.max_factor))
        if p.aspect is not None:
            stretch = math.sqrt((box.w / box.h) / (self._base_w / self._base_h))
            self._stretch = float(np.clip(stretch, p.aspect.min_factor, p.aspect.max_factor))

    def _redetect(self, views: Views) -> Candidate | None:
        """The learned re-detector's find, if it is due, sure, and looks like the target.

        On the first try after a loss it is seated on the last good box; later tries
        follow what it finds. A find it is sure of hands the target back to the filter
        when the appearance there matches the target's; the box takes its size.
        """
        p = self.params
        assert self._redetector is not None
        lost = self._lost_frames
        if lost < p.redetect_after or (lost - p.redetect_after) % p.redetect_every:
            return None
        box = self.box_px
        if max(box.w, box.h) < p.redetect_min_side_px:
            return None
        if not self._seated:
            self._redetector.seat(self.box_px)
            self._seated = True
        detection = self._redetector.search(views.colour_image)
        if detection.score < p.redetect_score:
            return None
        box = detection.box_px
        previous = self.box_px
        self._set_box(box)
        similarity = self._similarity(views, box.cx, box.cy)
        if similarity < p.handover_similarity:
            self._set_box(previous)
            return None
        candidate = self._locate(views, box.cx, box.cy)
        return Candidate(
            box.cx, box.cy, candidate.psr, similarity, candidate.features, candidate.pixels, (0, 0)
        )

    def _colour_usual(self, silhouette: Silhouette | None, ratio: float) -> bool:
        """Whether the silhouette's colour contrast is at least `ratio` times its mean.

        Always true for a target whose colours do not stand out from its surroundings
        (a mean under the colour model's min_contrast): a fall means nothing there.
        """
        if silhouette is None or self._contrast.mean < self.params.colour.min_contrast:
            return True
        return self._contrast.usual(silhouette.contrast, ratio)

    def update(self, image: npt.NDArray[np.uint8]) -> TrackResult:
        """Find the target in this frame.

        When lost, the box stays where the target was last seen, the filters do not
        learn, and each later frame searches a ring of windows around that box. The

        Raises:
            ValueError: a malformed frame, a frame of another size, or no init first.
        """
        if not self._started or self._filter is None or self._scale is None:
            raise ValueError("call init(frame, box) before update(frame)")
        return self._follow(self._views(image))

    def _follow(self, views: Views) -> TrackResult:
        """The filter's own step: track, or search while lost (see `update`)."""
        assert self._filter is not None and self._scale is not None
        p = self.params
        silhouette = None
        vouched = False
        if self._lost_frames == 0:
            best = self._locate(views, self._cx, self._cy)
            if self._colour is not None:
                silhouette = self._colour.silhouette(best.pixels, best.shift_cells, best.likelihood)
            judged = silhouette
            clear = silhouette is not None and silhouette.contrast >= p.colour.full_contrast
            # A texture that turns in view stops looking like the target's first
            # appearance; a clear colour silhouette under the box still vouches for it.
            looks_alike = best.similarity >= p.min_similarity or clear
            # A PSR far under its running mean: something covers the target, even
            # where the cover's own texture makes a peak clear enough for the threshold.
            # A clear colour silhouette vouches here too (a turning ball's PSR falls).
            colour_ok = self._colour_usual(silhouette, p.ok_contrast_ratio)
            vouched = clear and colour_ok
            usual = vouched or self._baseline.usual(best.psr, p.ok_psr_ratio)
            ok = best.psr >= p.mosse.psr_threshold and looks_alike and usual and colour_ok
        else:
            candidates = [self._locate(views, cx, cy) for cx, cy in self._search_centres()]
            best = max(candidates, key=lambda c: c.psr)
            judged = None
            if self._colour is not None:
                judged = self._colour.silhouette(best.pixels, best.shift_cells, best.likelihood)
            # The cover the target went behind may have a clear peak of its own: a
            # find must also reach what the target's PSR and colours usually are. A
            # turned texture may no longer look like the target; a clear silhouette
            # of its colours vouches for it instead, as while tracking.
            clear = judged is not None and judged.contrast >= p.colour.full_contrast
            ok = (
                best.psr >= p.reacquire_psr
                and (best.similarity >= p.reacquire_similarity or clear)
                and self._baseline.usual(best.psr, p.ok_psr_ratio)
                and self._colour_usual(judged, p.ok_contrast_ratio)
            )
            if not ok and self._redetector is not None:
                found = self._redetect(views)
                if found is not None:
                    best, ok, judged = found, True, None
                    # The re-detector vouches for the find: the filter learns it
                    # afresh, the means with it.
                    vouched = True
                    self._baseline.reset()
                    self._contrast.reset()
        if not ok:
            self._lost_frames += 1
            return TrackResult(self.box_px, best.psr, False, (best.cx, best.cy))
        self._lost_frames = 0
        self._seated = False
        learn = (
            vouched or self._baseline.usual(best.psr, p.learn_psr_ratio)
        ) and self._colour_usual(judged, p.learn_contrast_ratio)
        if learn:
            self._baseline.learnt(best.psr)
            if judged is not None:
                self._contrast.learnt(judged.contrast)
        k = self._px_per_cell()
        cx, cy, size_change = pull_to_silhouette(p.colour, silhouette, k, best.cx, best.cy)
        # The centre stays inside the frame, whatever the filter says.
        self._cx = min(max(cx, 0.0), float(self._frame_shape[1]))
        self._cy = min(max(cy, 0.0), float(self._frame_shape[0]))
        if not learn:
            # A target going behind something: follow where it is, but neither its
            # size (what shows of it shrinks) nor anything of the cover is learnt.
            return TrackResult(self.box_px, best.psr, True, (best.cx, best.cy))
        w, h = self._base_w * self._factor, self._base_h * self._factor
        change = self._scale.estimate(views.grey, self._cx, self._cy, w, h)
        self._scale.learn_estimated()
        if silhouette is not None and silhouette.weight > 0:
            limit = p.colour.max_scale_change
            change = min(max(change, 1.0 / limit), limit) * size_change
        factor = self._factor * change
        self._factor = float(np.clip(factor, p.scale.min_factor, p.scale.max_factor))
        if self._aspect is not None and p.aspect is not None:
            w, h = self._base_w * self._factor, self._base_h * self._factor
            turn = self._aspect.estimate(views.grey, self._cx, self._cy, w, h, self._stretch)
            if silhouette is not None and silhouette.weight > 0:
                # As for the size: a texture turning on a round target is no turn of it.
                limit = p.colour.max_scale_change
                turn = min(max(turn, 1.0 / limit), limit) ** (1.0 - silhouette.weight)
            stretch = self._stretch * turn
            self._stretch = float(np.clip(stretch, p.aspect.min_factor, p.aspect.max_factor))
            self._aspect.learn_estimated()
        # Learn from a window centred on the target at its new size (one cut for both).
        pixels = self._pixels(views, self._cx, self._cy)
        self._filter.update(self._channels(grey_float(pixels)), p.mosse.learning_rate)
        if self._colour is not None:
            self._colour.update(pixels)
        rate = p.appearance_rate
        blended = (1.0 - rate) * self._template + rate * self._appearance(views, self._cx, self._cy)
        self._template = unit(blended)
        return TrackResult(self.box_px, best.psr, True, (best.cx, best.cy))
