"""`sketchpilot collect` end to end on the simulator: its JSON is what scripts read."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pycocotools.coco import COCO

from sketchpilot.cli import main

pytestmark = pytest.mark.slow


def test_collect_prints_the_stats_as_json_and_leaves_a_coco_dataset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ball"
    # Hover and track from where the ball is first seen (no approach, no orbit).
    argv = ["collect", "--target", "ball", "--seconds", "3", "--distance", "5"]
    status = main([*argv, "--tracker", "truth", "--rate", "2", "--out", str(out), "--json"])
    assert status == 0
    report = json.loads(capsys.readouterr().out)
    assert {"images", "coverage", "mean_psr", "crashes"} <= set(report)
    assert report["crashes"] == 0
    assert report["images"] >= 5
    assert 0 < report["coverage"] <= 3 / 36  # hovering: one or two views of the ball
    coco = COCO(str(out / "annotations.json"))
    assert len(coco.getImgIds()) == report["images"]
    assert [c["name"] for c in coco.loadCats(coco.getCatIds())] == ["sports ball"]
