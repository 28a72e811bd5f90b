"""The default tracker's confidence while the target is hidden behind something.

A textured disc passes behind a textured vertical bar (`CrossingScene`, synthetic, no
data files): while the disc is out of sight the tracker must say so, must not learn
the bar and follow it, and must not take the bar for the target when it searches.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from vision_images import textured_frame, turning_ball

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.baseline import Baseline
from sketchpilot.vision.default import DefaultParams, DefaultTracker
from sketchpilot.vision.synthetic import CrossingParams, CrossingScene

# A slow pass gives the filter dozens of frames of a half-hidden target to learn the
# bar from: the case that made the tracker slide onto a post in the simulator.
SCENES = {
    "small-disc": (CrossingParams(speed_px_per_frame=1.0, n_frames=160), 2),
    "large-disc": (
        CrossingParams(
            speed_px_per_frame=1.0,
            n_frames=200,
            radius_px=25.0,
            start_x_px=40.0,
            bar_width_px=70.0,
        ),
        1,
    ),
}
# Hidden frames on which it may still say ok: it learns of the cover from a PSR fall.
GRACE_FRAMES = 3


@pytest.mark.parametrize("name", sorted(SCENES))
def test_a_target_behind_a_bar_is_reported_lost_and_found_again_when_it_comes_out(
    name: str,
) -> None:
    params, seed = SCENES[name]
    scene = CrossingScene(params, np.random.default_rng(seed))
    tracker = DefaultTracker(DefaultParams(), np.random.default_rng(0))
    tracker.init(scene.frame(0), scene.box(0))
    hidden_ok: list[int] = []
    hidden = 0
    tail_ok: list[bool] = []
    for k in range(1, scene.n_frames):
        result = tracker.update(scene.frame(k))
        truth = scene.box(k)
        iou = result.box_px.iou(truth)
        if result.ok:
            # Never ok on the bar: an ok box is centred on the disc (hidden or not).
            error = math.hypot(result.box_px.cx - truth.cx, result.box_px.cy - truth.cy)
            assert error < params.radius_px, (k, error)
        if scene.visible_share(k) == 0.0:
            hidden += 1
            if result.ok and hidden > GRACE_FRAMES:
                hidden_ok.append(k)
        if k >= scene.n_frames - 10:
            tail_ok.append(result.ok and iou >= 0.5)
    assert hidden >= 20
    assert hidden_ok == []
    # Re-found once it is out again, and held.
    assert all(tail_ok)


def test_a_ball_is_not_taken_for_the_bar_of_other_colours_that_hides_it() -> None:
    """A black-and-white ball whose texture turns (its PSR falls as it turns, so the
    PSR alone says little) is passed by a terracotta bar sliding across the view, as a
    vase passes in front of the ball while the drone circles it."""
    rng = np.random.default_rng(2)
    frames, balls = turning_ball(rng, 100)
    bar_w = 80
    bar = 0.4 * textured_frame(rng, 240, bar_w, blur=3.0) + 0.6 * np.array([60, 110, 190])
    tracker = DefaultTracker(DefaultParams(), np.random.default_rng(0))
    cx, cy, r = balls[0]
    tracker.init(frames[0], BoxPx.from_center(cx, cy, 2 * r, 2 * r))
    hidden = 0
    for k in range(1, len(frames)):
        image = frames[k].copy()
        x0 = 320 - 2 * k  # the bar's left edge, moving left 2 px a frame
        lo, hi = max(0, x0), min(320, x0 + bar_w)
        if hi > lo:
            image[:, lo:hi] = bar[:, lo - x0 : hi - x0].astype(np.uint8)
        result = tracker.update(image)
        cx, cy, r = balls[k]
        covered = lo <= cx - r and cx + r <= hi
        hidden = hidden + 1 if covered else 0
        if result.ok:
            assert hidden <= GRACE_FRAMES, k
            off = math.hypot(result.box_px.cx - cx, result.box_px.cy - cy) > r
            assert not (off and lo <= result.box_px.cx <= hi), k  # never on the bar


def test_the_baseline_waits_out_the_warm_up_and_falls_slower_than_it_rises() -> None:
    baseline = Baseline(warmup_frames=4, rise_rate=0.5, fall_rate=0.1)
    for psr in (60.0, 50.0, 20.0, 20.0):
        assert baseline.usual(1.0, 0.9)  # no judgement while warming up
        baseline.learnt(psr)
    # The mean starts halfway through the warm-up: the last two frames' average.
    assert baseline.mean == pytest.approx(20.0)
    baseline.learnt(20.0)
    assert not baseline.usual(3.0, 0.2) and baseline.usual(4.0, 0.2)
    baseline.learnt(40.0)  # a rise: half the way up
    assert baseline.mean == pytest.approx(30.0)
    baseline.learnt(0.0)  # a fall: a tenth of the way down, but the plain average of 5 is more
    assert baseline.mean == pytest.approx(30.0 - 30.0 / 5)
    for _ in range(20):
        baseline.learnt(0.0)
    assert baseline.mean == pytest.approx(24.0 * 0.9**20, rel=0.3)  # then a tenth a frame
    baseline.reset()
    assert baseline.mean == 0.0 and baseline.usual(0.0, 1.0)


@pytest.mark.parametrize(
    "bad",
    [
        {"ok_psr_ratio": 0.5, "learn_psr_ratio": 0.4},
        {"learn_psr_ratio": 1.5},
        {"psr_warmup_frames": 1},
        {"psr_fall_rate": 0.0},
        {"ok_contrast_ratio": 0.9},
    ],
)
def test_bad_baseline_settings_are_refused(bad: dict[str, object]) -> None:
    with pytest.raises(ValueError, match=r"ratio|warmup|rate"):
        DefaultParams(**bad)  # type: ignore[arg-type]
