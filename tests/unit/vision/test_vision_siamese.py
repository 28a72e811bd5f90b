"""NanoTrack v2 run by sketchpilot (ONNX Runtime), checked against OpenCV's own run."""

from __future__ import annotations

import numpy as np
import pytest

from sketchpilot.geometry import BoxPx
from sketchpilot.vision import siamese
from sketchpilot.vision.redetect import create_nano, nano_available
from sketchpilot.vision.siamese import SiameseTracker
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene


def _scene(seed: int) -> SyntheticScene:
    params = SyntheticParams(
        width_px=320,
        height_px=180,
        radius_px=16,
        scale_end=1.4,
        turn_end_rad=0.5,
        path_px=(80, 30),
        n_frames=40,
    )
    return SyntheticScene(params, np.random.default_rng(seed))


def _rect(box: BoxPx) -> tuple[int, int, int, int]:
    return (round(box.x), round(box.y), round(box.w), round(box.h))


@pytest.mark.skipif(not nano_available(), reason="this OpenCV build has no TrackerNano")
def test_it_reads_the_network_as_opencv_does_on_a_target_that_moves_grows_and_turns() -> None:
    scene = _scene(5)
    ours = SiameseTracker(scene.frame(0), scene.box(0))
    theirs = create_nano()
    theirs.init(scene.frame(0), _rect(scene.box(0)))
    for k in range(1, scene.n_frames):
        found = ours.search(scene.frame(k))
        _, rect = theirs.update(scene.frame(k))
        reference = BoxPx(*(float(v) for v in rect))
        # The same network on the same frames: the same place, much the same score.
        assert found.box_px.iou(reference) > 0.7, (k, found.box_px, reference)
        assert abs(found.score - float(theirs.getTrackingScore())) < 0.05
        assert found.box_px.iou(scene.box(k)) > 0.6


def test_the_template_is_kept_and_a_seat_only_moves_the_search() -> None:
    scene = _scene(2)
    tracker = SiameseTracker(scene.frame(0), scene.box(0))
    k = 30
    truth = scene.box(k)
    # Seated a box side off the target and a little too small.
    tracker.seat(BoxPx.from_center(truth.cx - truth.w, truth.cy, 0.8 * truth.w, 0.8 * truth.h))
    assert tracker.box_px.cx == pytest.approx(truth.cx - truth.w)
    found = tracker.search(scene.frame(k))
    assert found.score > 0.9
    # It finds the centre at once; the size follows at NanoTrack's rate.
    assert abs(found.box_px.cx - truth.cx) < 0.2 * truth.w
    assert abs(found.box_px.cy - truth.cy) < 0.2 * truth.h
    assert 0.8 * truth.w < found.box_px.w < truth.w


def test_on_a_frame_without_the_target_the_network_is_not_sure() -> None:
    scene = _scene(4)
    tracker = SiameseTracker(scene.frame(0), scene.box(0))
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, scene.frame(0).shape, dtype=np.uint8)
    assert tracker.search(noise).score < 0.5


def test_without_onnx_runtime_the_network_is_refused_with_what_to_do(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    siamese.network.cache_clear()
    monkeypatch.setattr(siamese, "runtime_available", lambda: False)
    try:
        with pytest.raises(RuntimeError, match="ONNX Runtime"):
            siamese.network()
    finally:
        siamese.network.cache_clear()


def test_a_target_selected_smaller_than_the_smallest_side_is_not_blown_up() -> None:
    params = SyntheticParams(
        width_px=320, height_px=180, radius_px=3, scale_end=1.0, path_px=(40, 10), n_frames=30
    )
    scene = SyntheticScene(params, np.random.default_rng(3))
    first = scene.box(0)
    assert max(first.w, first.h) < siamese.SiameseParams().min_side_px
    tracker = SiameseTracker(scene.frame(0), first)
    template = tracker.template_features.copy()
    for k in range(1, scene.n_frames):
        found = tracker.search(scene.frame(k))
    # Its box keeps the small target's size (OpenCV's and pysot's floor of 10 px would
    # make it a box mostly of background), and the template is the first frame's still.
    assert found.box_px.w <= first.w + 1 and found.box_px.h <= first.h + 1
    assert found.box_px.iou(scene.box(scene.n_frames - 1)) > 0.5
    assert np.array_equal(tracker.template_features, template)


def test_the_joined_search_file_gives_what_backbone_and_head_give_at_any_search_size() -> None:
    ort = pytest.importorskip("onnxruntime")
    backbone, head = (
        ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        for path in siamese.model_paths()
    )
    joined = ort.InferenceSession(
        str(siamese.search_model_path()), providers=["CPUExecutionProvider"]
    )
    rng = np.random.default_rng(3)
    template = rng.standard_normal((1, 48, 8, 8)).astype(np.float32)
    for side, cells in ((255, 16), (223, 14), (207, 13), (143, 9)):
        patch = rng.uniform(0, 255, (1, 3, side, side)).astype(np.float32)
        features = backbone.run(None, {"input": patch})[0]
        apart = head.run(None, {"input1": template, "input2": features})
        together = joined.run(None, {"input": patch, "input1": template})
        assert [o.shape for o in together] == [(1, 2, cells, cells), (1, 4, cells, cells)]
        for a, b in zip(apart, together, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("search_px", [255, 223, 207])
def test_a_smaller_search_finds_a_moved_target_where_it_is(search_px: int) -> None:
    # The cells' centres follow the search's size (an odd count of cells has none in
    # the middle): a 56 px target that stays is found within 3 px, one moved by up to
    # half its side within 6 px (the cosine window holds it back a little). Cells
    # placed as if their count were even put it 6-12 px off at 207 px.
    params = SyntheticParams(
        width_px=320, height_px=180, radius_px=28, scale_end=1.0, path_px=(0, 0), n_frames=2
    )
    scene = SyntheticScene(params, np.random.default_rng(4))
    first, box = scene.frame(0), scene.box(0)
    for dx, dy in ((0, 0), (20, 0), (0, -20), (-24, 16)):
        tracker = SiameseTracker(first, box, siamese.SiameseParams(search_px=search_px))
        found = tracker.search(np.roll(first, (dy, dx), axis=(0, 1)))
        error = max(abs(found.box_px.cx - box.cx - dx), abs(found.box_px.cy - box.cy - dy))
        assert found.score > 0.9 and error < (3.0 if dx == dy == 0 else 6.0), (dx, dy, found)


@pytest.mark.parametrize("search_px", [254, 256, 127, 271, 207.0, True])
def test_a_search_size_the_network_cannot_take_is_refused(search_px: object) -> None:
    with pytest.raises(ValueError, match="search_px"):
        siamese.SiameseParams(search_px=search_px)  # type: ignore[arg-type]
