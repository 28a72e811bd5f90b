"""The learned tracker: NanoTrack v2 finds, a checking filter gives the PSR and an honest ok."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.siamese import SiameseParams
from sketchpilot.vision.synthetic import (
    CrossingParams,
    CrossingScene,
    SyntheticParams,
    SyntheticScene,
)
from sketchpilot.vision.tracker import TrackResult

# Every check off: ok whenever the network is sure.
UNCHECKED = LearnedParams(
    agree_share=1e9, ok_psr=-1e9, ok_similarity=-1.0, vouch_similarity=-1.0, jump_share=1e9
)


def _tracker(params: LearnedParams | None = None) -> LearnedTracker:
    return LearnedTracker(params or LearnedParams(), np.random.default_rng(0))


def test_it_follows_a_target_that_moves_grows_and_turns_with_a_paper_scale_psr() -> None:
    params = SyntheticParams(
        width_px=320,
        height_px=180,
        radius_px=16,
        scale_end=1.5,
        turn_end_rad=0.6,
        path_px=(80, 30),
        n_frames=60,
    )
    scene = SyntheticScene(params, np.random.default_rng(1))
    tracker = _tracker()
    tracker.init(scene.frame(0), scene.box(0))
    results = [tracker.update(scene.frame(k)) for k in range(1, scene.n_frames)]
    ious = [r.box_px.iou(scene.box(k + 1)) for k, r in enumerate(results)]
    # On the target throughout (its size follows a growing disc at NanoTrack's rate).
    assert min(ious) > 0.35 and float(np.mean(ious)) > 0.6, ious
    assert sum(r.ok for r in results) >= 0.9 * len(results)
    # A PSR read as the paper's: well above its 7 when tracking.
    assert float(np.median([r.psr for r in results])) > 10
    # The network is asked on one frame in three at least (the filter coasts between).
    coast = tracker.params.coast_frames
    assert len(results) / (coast + 1) <= tracker.asked < len(results)


def _off_target_ok(params: LearnedParams, seed: int) -> tuple[int, int]:
    """(ok frames with the disc wholly behind the bar or the box off it, ok frames)."""
    scene = CrossingScene(
        CrossingParams(speed_px_per_frame=1.0, n_frames=160), np.random.default_rng(seed)
    )
    tracker = _tracker(params)
    tracker.init(scene.frame(0), scene.box(0))
    off = ok = 0
    for k in range(1, scene.n_frames):
        result = tracker.update(scene.frame(k))
        if result.ok:
            ok += 1
            hidden = scene.visible_share(k) == 0
            off += hidden or result.box_px.iou(scene.box(k)) < 0.3
    return off, ok


def test_a_target_going_behind_a_post_is_not_ok_on_the_post() -> None:
    # The benchmark's synth-behind-bar scene with four seeds; on each the network,
    # still sure, stays on the bar while the disc goes behind it. On seeds 4 and 8 the
    # bar's edge has a grey picture much like the disc's, which a grey look let
    # through for 60-70 frames; its colours are another's. (The network's sums differ
    # a little from one CPU to another, so a frame or two at the edge of the bar may
    # go either way.)
    seeds = (1, 2, 4, 8)
    runs = [_off_target_ok(LearnedParams(), seed) for seed in seeds]
    off, ok = sum(r[0] for r in runs), sum(r[1] for r in runs)
    assert off <= 4 and ok > 250, runs
    # The network's score alone says ok on the bar: the checks are what keep it honest.
    unchecked = [_off_target_ok(UNCHECKED, seed)[0] for seed in seeds]
    assert sum(unchecked) > 200, unchecked


def test_after_a_jump_frames_are_ok_only_once_the_box_looks_like_the_target() -> None:
    params = SyntheticParams(
        width_px=320, height_px=180, radius_px=16, scale_end=1.0, path_px=(20, 0), n_frames=40
    )
    scene = SyntheticScene(params, np.random.default_rng(2))
    frames = [scene.frame(k) for k in range(scene.n_frames)]
    # From the 20th frame on the picture is shifted by 1.5 box sides: the target
    # seems to jump (the network follows in two or three frames, its cosine window
    # holding it back, no step more than a side: the shipped settings measure a jump
    # over two frames). NanoTrack's own 255 px search, which reaches that far in a
    # frame or two; the shipped 207 px one follows so far a jump over more frames,
    # which the PSR's rejoin check holds back instead (below).
    shift = round(1.5 * scene.box(20).w)
    shipped = LearnedParams(siamese=SiameseParams())
    for vouch, ok_after in ((shipped.vouch_similarity, True), (1.0, False)):
        tracker = _tracker(dataclasses.replace(shipped, vouch_similarity=vouch))
        tracker.init(frames[0], scene.box(0))
        assert all(tracker.update(frames[k]).ok for k in range(1, 20))
        after = [tracker.update(np.roll(frames[k], shift, axis=1)) for k in range(20, 30)]
        assert abs(after[-1].box_px.cx - scene.box(29).cx - shift) < 4
        # It is the target still: it looks as before, so the jump is vouched for; when
        # the look asked for is one nothing reaches, no frame after the jump is ok.
        assert all(r.ok for r in after[4:]) if ok_after else not any(r.ok for r in after)
        # An unvouched jump is not held either: the flight calls it a loss.
        assert ok_after or not any(r.held for r in after[:4])


def test_a_box_that_passes_every_check_but_the_look_is_held_and_not_ok() -> None:
    params = SyntheticParams(
        width_px=320, height_px=180, radius_px=16, scale_end=1.0, path_px=(30, 10), n_frames=30
    )
    scene = SyntheticScene(params, np.random.default_rng(4))
    for look, held_expected in ((LearnedParams().ok_similarity, False), (1.0, True)):
        tracker = _tracker(LearnedParams(ok_similarity=look))
        tracker.init(scene.frame(0), scene.box(0))
        results = [tracker.update(scene.frame(k)) for k in range(1, scene.n_frames)]
        assert all(r.box_px.iou(scene.box(k + 1)) > 0.5 for k, r in enumerate(results))
        if held_expected:
            # A look nothing reaches: never ok, but held while the network is sure (the
            # filter, which then never learns, disagrees on a few frames).
            assert not any(r.ok for r in results)
            assert sum(r.held for r in results) >= 0.8 * len(results)
        else:
            assert sum(r.ok for r in results) >= 0.9 * len(results)
    # Held for held_frames frames in a row at most: then a loss, the flight searches.
    tracker = _tracker(LearnedParams(ok_similarity=1.0, held_frames=5))
    tracker.init(scene.frame(0), scene.box(0))
    held = [tracker.update(scene.frame(k)).held for k in range(1, scene.n_frames)]
    runs = "".join("h" if h else "." for h in held).split(".")
    assert max(len(r) for r in runs) == 5 and sum(held) >= 15, held


def test_frames_of_another_size_or_before_init_and_bad_settings_are_refused() -> None:
    scene = SyntheticScene(SyntheticParams(width_px=320, height_px=180), np.random.default_rng(0))
    tracker = _tracker()
    with pytest.raises(ValueError, match="init"):
        tracker.update(scene.frame(0))
    tracker.init(scene.frame(0), scene.box(0))
    with pytest.raises(ValueError):
        tracker.update(np.zeros((90, 160, 3), np.uint8))
    for bad in (
        {"window_cells": 8},
        {"window_cells": 48.0},
        {"padding": 0.5},
        {"look_rate": 0.0},
        {"sure_score": 1.5},
        {"agree_share": -1.0},
        {"jump_share": 0.0},
        {"jump_frames": 0},
        {"coast_frames": -1},
        {"coast_frames": 1.0},
        {"ok_similarity": 2.0},
        {"ok_psr": float("nan")},
    ):
        with pytest.raises(ValueError):
            LearnedParams(**bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="Generator"):
        LearnedTracker(LearnedParams(), None)  # type: ignore[arg-type]


def _rejoins(results: list[TrackResult], params: LearnedParams) -> int:
    """How often ok came back after a frame that was not; each must have had the
    rejoin PSR, or rejoin_frames frames in a row at ok_psr (ending with it)."""
    count = 0
    for k in range(1, len(results)):
        if results[k].ok and not results[k - 1].ok:
            count += 1
            steady = results[k + 1 - params.rejoin_frames : k + 1]
            assert results[k].psr >= params.rejoin_psr or (
                len(steady) == params.rejoin_frames and all(r.psr >= params.ok_psr for r in steady)
            ), k
    return count


def test_after_a_frame_that_was_not_ok_ok_needs_the_rejoin_psr_or_steady_frames() -> None:
    shipped = LearnedParams()
    # A jump of 1.2 box sides: a frame or two not ok, then ok again.
    params = SyntheticParams(
        width_px=320, height_px=180, radius_px=16, scale_end=1.0, path_px=(20, 0), n_frames=40
    )
    scene = SyntheticScene(params, np.random.default_rng(2))
    shift = round(1.2 * scene.box(20).w)
    tracker = _tracker(shipped)
    tracker.init(scene.frame(0), scene.box(0))
    frames = [scene.frame(k) for k in range(1, 20)]
    frames += [np.roll(scene.frame(k), shift, axis=1) for k in range(20, 40)]
    results = [tracker.update(frame) for frame in frames]
    assert _rejoins(results, shipped) >= 1 and results[-1].ok
    # The crossing of seed 4: as the disc slides behind the bar the network, still
    # sure, stays on the bar's edge, where the filter's PSR sits between ok_psr and
    # rejoin_psr. Rejoining at ok_psr (and learning there) taught the filter the bar:
    # ok on the bar for most of the pass (measured without the filter's coasting, which
    # also waits for rejoin_psr and changes what the filter learns when).
    assert _off_target_ok(shipped, 4)[0] <= 4
    alone = dataclasses.replace(shipped, coast_frames=0)
    assert _off_target_ok(alone, 4)[0] <= 4
    assert _off_target_ok(dataclasses.replace(alone, rejoin_psr=alone.ok_psr), 4)[0] > 30
