"""The learned re-detector: the shipped NanoTrack v2 files, seating and searching."""

from __future__ import annotations

import numpy as np

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.siamese import SiameseTracker, model_paths
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene


def test_model_files_ship_with_the_package_and_their_licence() -> None:
    backbone, head = model_paths()
    assert backbone.stat().st_size > 500_000 and head.stat().st_size > 500_000
    folder = backbone.parent
    assert "Apache License" in (folder / "LICENSE").read_text()
    assert "Apache License" in (folder / "NOTICE").read_text()


def test_seated_away_from_the_start_it_finds_the_target_where_it_moved() -> None:
    scene = SyntheticScene(
        SyntheticParams(radius_px=14, scale_end=1.0, path_px=(150, 60), n_frames=60),
        np.random.default_rng(3),
    )
    first = scene.box(0)
    redetector = SiameseTracker(scene.frame(0), first)
    k = 40
    truth = scene.box(k)
    # Seated a box side off the target, where a correlation filter might have lost it.
    redetector.seat(
        BoxPx.from_center(truth.cx + truth.w, truth.cy - 0.5 * truth.h, truth.w, truth.h)
    )
    found = redetector.search(scene.frame(k))
    assert found.score > 0.5
    assert found.box_px.iou(truth) > 0.5
    assert abs(found.box_px.cx - first.cx) > 20  # not simply the first frame's position
