"""The default tracker on small targets, turning targets, and its learned re-detector.

Synthetic sequences only (no data files): a textured disc over a textured, panning
background (`sketchpilot.vision.synthetic`), and a textured patch that stretches.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import numpy.typing as npt
import pytest
from vision_images import textured_frame

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.default import DefaultParams, DefaultTracker
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene

Frames = list[npt.NDArray[np.uint8]]


def _render(scene: SyntheticScene) -> tuple[Frames, list[BoxPx]]:
    n = scene.n_frames
    return [scene.frame(k) for k in range(n)], [scene.box(k) for k in range(n)]


def _follow(
    params: DefaultParams, frames: Frames, boxes: list[BoxPx]
) -> tuple[list[float], list[bool], list[float]]:
    """IoU, ok and centre error (px) on each frame after the first."""
    tracker = DefaultTracker(params, np.random.default_rng(0))
    tracker.init(frames[0], boxes[0])
    ious, oks, errors = [], [], []
    for image, truth in zip(frames[1:], boxes[1:], strict=True):
        result = tracker.update(image)
        ious.append(result.box_px.iou(truth))
        oks.append(result.ok)
        errors.append(math.hypot(result.box_px.cx - truth.cx, result.box_px.cy - truth.cy))
    return ious, oks, errors


@pytest.mark.parametrize("radius_px", [4.0, 6.0])
def test_a_target_of_8_to_12_px_is_tracked_through_a_pan(radius_px: float) -> None:
    scene = SyntheticScene(
        SyntheticParams(
            width_px=320,
            height_px=180,
            radius_px=radius_px,
            scale_end=1.2,
            path_px=(60, 30),
            n_frames=60,
        ),
        np.random.default_rng(1),
    )
    ious, oks, errors = _follow(DefaultParams(), *_render(scene))
    # On the target within 2 px on every frame, reported on it, and boxes that overlap.
    assert max(errors) < 2.0
    assert np.mean(oks) > 0.9
    assert np.mean(np.array(ious) > 0.5) > 0.9


def test_a_small_box_costs_fewer_cells_than_a_large_one() -> None:
    """The filter's window shrinks with a box under 16 px (cells_per_side), and stays
    at max_cells from 16 px up; without cells_per_side every box gets max_cells."""
    image = textured_frame(np.random.default_rng(9))
    cells = {}
    for side in (8, 12, 16, 40):
        tracker = DefaultTracker(DefaultParams(), np.random.default_rng(0))
        tracker.init(image, BoxPx(100, 80, side, side))
        cells[side] = tracker.window_cells
        flat = DefaultTracker(DefaultParams(cells_per_side=0), np.random.default_rng(0))
        flat.init(image, BoxPx(100, 80, side, side))
        assert flat.window_cells == (64, 64)
    assert cells[8] == (32, 32) and cells[12] == (48, 48)
    assert cells[16] == cells[40] == (64, 64)


def _stretching_patch(n: int) -> tuple[list[npt.NDArray[np.uint8]], list[BoxPx]]:
    """A textured 36x24 patch whose width grows 25 % and height shrinks as much."""
    rng = np.random.default_rng(4)
    wall = textured_frame(rng, 240, 320, blur=1.5)  # the same colours as the patch
    patch = textured_frame(rng, 48, 72, blur=1.5)
    frames, boxes = [], []
    for k in range(n):
        a = 1.25 ** (k / (n - 1))
        w, h = round(36 * a), round(24 / a)
        image = wall.copy()
        x0, y0 = 160 - w // 2, 120 - h // 2
        image[y0 : y0 + h, x0 : x0 + w] = cv2.resize(patch, (w, h), interpolation=cv2.INTER_AREA)
        frames.append(image)
        boxes.append(BoxPx(x0, y0, w, h))
    return frames, boxes


def test_the_aspect_search_follows_a_target_that_turns_in_view() -> None:
    frames, boxes = _stretching_patch(40)
    with_aspect = DefaultTracker(DefaultParams(), np.random.default_rng(0))
    without = DefaultTracker(DefaultParams(aspect=None), np.random.default_rng(0))
    for tracker in (with_aspect, without):
        tracker.init(frames[0], boxes[0])
        for image in frames[1:]:
            result = tracker.update(image)
            assert result.ok
    truth = boxes[-1].w / boxes[-1].h
    first = boxes[0].w / boxes[0].h
    box = with_aspect.box_px
    # At least half of the change of aspect (1.5 to 2.3), and closer than without.
    assert box.w / box.h > first + 0.5 * (truth - first)
    assert with_aspect.box_px.iou(boxes[-1]) > without.box_px.iou(boxes[-1])


def test_the_re_detector_hands_a_lost_target_back_to_the_filter() -> None:
    """Hidden for 12 frames while it moves on, the target is found again only by the
    learned re-detector (the ring search is off), and `ok` holds only on the target."""
    scene = SyntheticScene(
        SyntheticParams(
            width_px=320,
            height_px=180,
            radius_px=10,
            scale_end=1.0,
            path_px=(50, 25),
            n_frames=60,
            occluded_frames=(20, 32),
        ),
        np.random.default_rng(5),
    )
    frames, boxes = _render(scene)
    base = DefaultParams(search_rings=0)
    without_ious, without_oks, _ = _follow(base, frames, boxes)
    ious, oks, _ = _follow(dataclasses.replace(base, redetect=True), frames, boxes)
    after = slice(40, 59)  # frames 41-59, well after the card has gone
    assert not any(without_oks[after]) and max(without_ious[after]) < 0.2
    assert all(oks[after]) and min(ious[after]) > 0.5
    # Honest while it was lost: no frame reported on target away from it.
    assert all(iou > 0.3 for iou, ok in zip(ious, oks, strict=True) if ok)


@pytest.mark.parametrize(
    "bad",
    [
        {"redetect_after": 0},
        {"redetect_every": 0},
        {"redetect_score": 1.5},
        {"redetect_min_side_px": -1.0},
        {"cells_per_side": 0.5},
        {"cells_per_side": float("inf")},
        {"cells_per_side": float("nan")},
        {"handover_similarity": 1.0},
        {"aspect": "wide"},
    ],
)
def test_bad_re_detector_and_aspect_settings_are_refused(bad: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        DefaultParams(**bad)  # type: ignore[arg-type]
