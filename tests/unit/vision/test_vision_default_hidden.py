"""The default tracker's confidence while the target is hidden behind something.

A textured disc passes behind a textured vertical bar (`CrossingScene`, synthetic, no
data files): while the disc is out of sight the tracker must say so, must not learn
the bar and follow it, and must not take the bar for the target when it searches.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sketchpilot.vision.baseline import PsrBaseline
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


def test_the_psr_baseline_waits_out_the_warm_up_and_falls_slower_than_it_rises() -> None:
    baseline = PsrBaseline(warmup_frames=4, rise_rate=0.5, fall_rate=0.1)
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
    ],
)
def test_bad_psr_baseline_settings_are_refused(bad: dict[str, object]) -> None:
    with pytest.raises(ValueError, match=r"ratio|warmup|rate"):
        DefaultParams(**bad)  # type: ignore[arg-type]
