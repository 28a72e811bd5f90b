"""The learned tracker's fade check: a target sliding behind something teaches the
filter nothing, so the filter does not learn the occluder and say ok on it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.synthetic import (
    CrossingParams,
    CrossingScene,
    SyntheticParams,
    SyntheticScene,
)

SHIPPED = LearnedParams()
NO_FADE = dataclasses.replace(SHIPPED, fade_share=0.0)
# bench/tracker.py's synth-behind-bar: a 24 px disc behind a 50 px bar.
BAR = CrossingParams(speed_px_per_frame=1.0, n_frames=160)
# A 50 px disc behind a 70 px post, slowly: it is wholly hidden for about 20 frames.
POST = CrossingParams(
    speed_px_per_frame=1.0, n_frames=160, radius_px=25, start_x_px=40, bar_width_px=70
)


def _ok_frames(params: LearnedParams, scene: CrossingScene) -> tuple[int, int]:
    """(ok frames with the disc wholly hidden or the box off it, ok frames on it)."""
    tracker = LearnedTracker(params, np.random.default_rng(0))
    tracker.init(scene.frame(0), scene.box(0))
    off = on = 0
    for k in range(1, scene.n_frames):
        result = tracker.update(scene.frame(k))
        if result.ok:
            iou = result.box_px.iou(scene.box(k))
            hidden = scene.visible_share(k) == 0 or iou < 0.3
            off += hidden
            on += not hidden
    return off, on


@pytest.mark.parametrize(("crossing", "seeds"), [(BAR, (20, 23)), (POST, (15, 21))])
def test_a_target_sliding_behind_a_post_does_not_teach_the_filter_the_post(
    crossing: CrossingParams, seeds: tuple[int, ...]
) -> None:
    # On these textures the network stays sure on the post's edge as the disc goes
    # behind it, and the box there keeps the disc's colours: without the fade check the
    # filter learnt the edge over the frames the disc faded from it (its PSR falling,
    # the box shrinking to the visible part) and then said ok on the post for 50-70
    # frames. (The network's sums differ a little from one CPU to another: the bounds
    # leave room for a few frames either way.)
    scenes = [CrossingScene(crossing, np.random.default_rng(seed)) for seed in seeds]
    fading = [_ok_frames(SHIPPED, scene) for scene in scenes]
    learning = [_ok_frames(NO_FADE, scene) for scene in scenes]
    assert sum(off for off, _ in fading) <= 10, fading
    assert sum(off for off, _ in learning) >= 80, learning
    # The frames on the disc stay ok, nearly all of those said ok without the check.
    for (_, on), (_, on_learning) in zip(fading, learning, strict=True):
        assert on >= 0.8 * on_learning and on >= 40, (fading, learning)


def test_a_target_that_recedes_and_turns_keeps_teaching_the_filter() -> None:
    # Its box shrinks to a third of its area and its picture turns, so its PSR falls
    # as well; but it keeps its colours, so every frame may teach and ok holds. Were
    # the look left out of the check (fade_similarity 1: all but off), the filter would
    # stop learning the turning disc and fall behind it for good (on this seed: ok on
    # 50 of 89 frames).
    params = SyntheticParams(
        width_px=320,
        height_px=180,
        radius_px=30,
        scale_end=0.55,
        turn_end_rad=1.0,
        path_px=(60, 20),
        n_frames=90,
    )
    counts = []
    for tracker_params in (SHIPPED, dataclasses.replace(SHIPPED, fade_similarity=1.0)):
        scene = SyntheticScene(params, np.random.default_rng(7))
        tracker = LearnedTracker(tracker_params, np.random.default_rng(0))
        tracker.init(scene.frame(0), scene.box(0))
        results = [tracker.update(scene.frame(k)) for k in range(1, scene.n_frames)]
        assert np.mean([r.box_px.iou(scene.box(k + 1)) for k, r in enumerate(results)]) > 0.6
        counts.append(sum(r.ok for r in results))
    frames = params.n_frames - 1
    assert counts[0] >= 0.95 * frames and counts[1] <= 0.8 * frames, counts


@pytest.mark.parametrize(
    "bad",
    [
        {"fade_share": -0.1},
        {"fade_share": 1.5},
        {"fade_share": float("nan")},
        {"fade_area": 0.0},
        {"fade_area": 1.2},
        {"fade_area": float("nan")},
        {"fade_similarity": 1.5},
        {"fade_similarity": float("nan")},
        {"fade_frames": 0},
        {"fade_frames": 2.5},
        {"fade_frames": True},
    ],
)
def test_fade_settings_out_of_range_are_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="fade"):
        LearnedParams(**bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "edge",
    [{"fade_share": 0.0}, {"fade_share": 1.0}, {"fade_area": 1.0}, {"fade_similarity": -1.0}],
)
def test_fade_settings_at_their_edges_are_taken(edge: dict[str, float]) -> None:
    params = LearnedParams(**edge)  # type: ignore[arg-type]
    assert all(getattr(params, name) == value for name, value in edge.items())
