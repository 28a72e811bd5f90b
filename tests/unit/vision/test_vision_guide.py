"""The learned guide: when NanoTrack v2 is asked, what it costs, its settings.

Synthetic sequences only (`sketchpilot.vision.synthetic`): a textured disc over a
textured, panning background, or passing behind a textured bar.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.default import DefaultParams, DefaultTracker
from sketchpilot.vision.guide import GuideParams
from sketchpilot.vision.synthetic import (
    CrossingParams,
    CrossingScene,
    SyntheticParams,
    SyntheticScene,
)


def _scene(radius_px: float, seed: int, **changes: object) -> SyntheticScene:
    params = SyntheticParams(
        width_px=320, height_px=180, radius_px=radius_px, scale_end=1.0, path_px=(50, 25)
    )
    return SyntheticScene(dataclasses.replace(params, **changes), np.random.default_rng(seed))


def _run(
    params: DefaultParams, scene: SyntheticScene, frames: int
) -> tuple[DefaultTracker, list[float], list[bool]]:
    tracker = DefaultTracker(params, np.random.default_rng(0))
    tracker.init(scene.frame(0), scene.box(0))
    ious, oks = [], []
    for k in range(1, frames):
        result = tracker.update(scene.frame(k))
        ious.append(result.box_px.iou(scene.box(k)))
        oks.append(result.ok)
    return tracker, ious, oks


def test_a_small_target_never_asks_the_guide() -> None:
    """Below min_side_px the network is not run: a small box costs the filter alone."""
    scene = _scene(5, 6, n_frames=20)
    tracker, ious, oks = _run(DefaultParams(guide=GuideParams()), scene, 20)
    assert tracker.guide_asked == 0
    assert all(oks) and min(ious) > 0.5


def test_while_the_guide_leads_it_is_asked_every_few_frames_and_sets_the_size() -> None:
    scene = _scene(14, 7, n_frames=31, scale_end=1.3)
    params = DefaultParams(guide=GuideParams(every_frames=4, max_every_frames=4))
    tracker, ious, oks = _run(params, scene, 29)
    assert all(oks) and min(ious) > 0.5
    # Sure all along: asked on every fourth frame only (frames 4, 8, ..., 28).
    assert tracker.guide_asked == 28 // 4
    size = tracker.box_px.w, tracker.box_px.h
    # Frames 29 and 30 are not asked about: the target grows, the box keeps its size.
    for k in (29, 30):
        tracker.update(scene.frame(k))
    assert tracker.guide_asked == 7
    assert (tracker.box_px.w, tracker.box_px.h) == pytest.approx(size)


def test_while_filter_and_network_agree_the_network_is_asked_less_and_less() -> None:
    """Waits growing from 2 to 4 frames while they agree, against every 2nd frame."""
    scene = _scene(14, 7, n_frames=29)
    steady, _, _ = _run(DefaultParams(guide=GuideParams(max_every_frames=2)), scene, 29)
    tracker, ious, oks = _run(DefaultParams(guide=GuideParams(max_every_frames=4)), scene, 29)
    assert steady.guide_asked == 28 // 2
    # At most 7 asks if they agreed every time (frames 2, 5, 9, ...); a few disagree.
    assert 7 <= tracker.guide_asked <= 10
    assert all(oks) and min(ious) > 0.5


def test_the_learned_tracker_says_no_ok_while_the_target_is_behind_a_bar() -> None:
    """The network is sure of some patch while the disc is hidden; the box may go
    there, but ok is not reported until the box looks like the disc again."""
    # Hidden from frame 86 to 113 (as bench/tracker.py's synth-behind-bar, same seed).
    params = CrossingParams(speed_px_per_frame=1.0, n_frames=145)
    scene = CrossingScene(params, np.random.default_rng([0, 100]))
    tracker = DefaultTracker(DefaultParams(guide=GuideParams()), np.random.default_rng(0))
    tracker.init(scene.frame(0), scene.box(0))
    hidden = hidden_frames = 0
    off_ok: list[int] = []
    for k in range(1, scene.n_frames):
        result = tracker.update(scene.frame(k))
        truth = scene.box(k)
        hidden = hidden + 1 if scene.visible_share(k) == 0.0 else 0
        hidden_frames += hidden > 0
        error = math.hypot(result.box_px.cx - truth.cx, result.box_px.cy - truth.cy)
        # A few frames of grace once it is wholly hidden, as for the default.
        if result.ok and (hidden > 3 or error >= params.radius_px):
            off_ok.append(k)
    assert hidden_frames >= 20 and tracker.guide_asked > 0
    assert off_ok == []


@pytest.mark.parametrize(
    "changes",
    [
        {"every_frames": 0},
        {"every_frames": 1.5},
        {"every_frames": True},
        {"doubt_every": 0},
        {"max_every_frames": 1},  # below every_frames
        {"min_side_px": -1.0},
        {"score": 0.97},  # above far_score
        {"far_score": 1.5},
        {"relearn_rate": 0.0},
        {"near_share": 2.0},
        {"vouch_similarity": 1.5},
        {"agree_iou": -0.1},
    ],
)
def test_bad_guide_settings_are_refused(changes: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        GuideParams(**changes)  # type: ignore[arg-type]


def test_the_guide_setting_must_be_guide_params() -> None:
    with pytest.raises(ValueError, match="guide"):
        DefaultParams(guide=BoxPx(0, 0, 1, 1))  # type: ignore[arg-type]
