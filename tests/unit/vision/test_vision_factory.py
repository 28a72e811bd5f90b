"""make_tracker: the trackers by name."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sketchpilot.vision import factory, siamese
from sketchpilot.vision.default import DefaultTracker
from sketchpilot.vision.factory import TRACKER_KINDS, make_tracker
from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.mosse import MosseTracker
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene


def test_make_tracker_builds_each_kind_with_default_parameters() -> None:
    assert TRACKER_KINDS == ("default", "learned", "filter", "paper")
    # The default is the learned tracker; the filter the default was before stays.
    for kind in ("default", "learned"):
        learned = make_tracker(kind, np.random.default_rng(0))
        assert isinstance(learned, LearnedTracker) and learned.params == LearnedParams()
        assert learned.params.siamese.search_px == 223
    assert set(factory.NETWORK_KINDS) == {"default", "learned"}
    # Flight logs name the tracker that flew, whatever it was asked for by.
    assert [factory.tracker_name(k) for k in TRACKER_KINDS] == [
        "learned",
        "learned",
        "filter",
        "paper",
    ]
    filter_ = make_tracker("filter", np.random.default_rng(0))
    assert isinstance(filter_, DefaultTracker) and not filter_.params.redetect
    paper = make_tracker("paper", np.random.default_rng(0))
    assert isinstance(paper, MosseTracker)
    assert paper.params.learning_rate == 0.125


def test_the_learned_tracker_asks_its_network_on_a_mid_size_target() -> None:
    params = SyntheticParams(
        width_px=320, height_px=180, radius_px=14, scale_end=1.0, path_px=(40, 20), n_frames=12
    )
    scene = SyntheticScene(params, np.random.default_rng(7))
    tracker = make_tracker("learned", np.random.default_rng(0))
    assert isinstance(tracker, LearnedTracker)
    tracker.init(scene.frame(0), scene.box(0))
    results = [tracker.update(scene.frame(k)) for k in range(1, 12)]
    assert all(r.ok and r.box_px.iou(scene.box(k + 1)) > 0.5 for k, r in enumerate(results))
    # (on one frame in three at least: the checking filter coasts between)
    assert 11 / 3 <= tracker.asked <= 11


def test_without_onnx_runtime_the_learned_tracker_is_refused_with_what_to_do(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(factory, "runtime_available", lambda: False)
    for kind in ("default", "learned"):
        with pytest.raises(ValueError, match=r"ONNX Runtime .* use --tracker filter"):
            make_tracker(kind, np.random.default_rng(0))
    assert isinstance(make_tracker("filter", np.random.default_rng(0)), DefaultTracker)


def test_make_tracker_rejects_an_unknown_kind_or_a_missing_generator() -> None:
    with pytest.raises(ValueError, match="unknown tracker 'csrt'"):
        make_tracker("csrt", np.random.default_rng(0))
    with pytest.raises(ValueError, match="Generator"):
        make_tracker("default", None)  # type: ignore[arg-type]


def test_a_damaged_model_file_is_refused_when_the_tracker_is_made(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    damaged = tmp_path / "backbone.onnx"
    damaged.write_bytes(b"\x08\x07 not a model, cut short")
    good_backbone, good_head = siamese.model_paths()
    monkeypatch.setattr(siamese, "model_paths", lambda: (damaged, good_head))
    siamese.network.cache_clear()
    try:
        with pytest.raises(ValueError, match=r"network would not load .* reinstall"):
            make_tracker("learned", np.random.default_rng(0))
    finally:
        siamese.network.cache_clear()
    monkeypatch.undo()
    assert siamese.model_paths() == (good_backbone, good_head)
    assert isinstance(make_tracker("learned", np.random.default_rng(0)), LearnedTracker)
