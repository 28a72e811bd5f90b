"""Overlays drawn from a TrackResult."""

from __future__ import annotations

import numpy as np
import pytest

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.draw import LOST_BGR, OK_BGR, draw_track
from sketchpilot.vision.tracker import TrackResult


def test_draw_track_outlines_the_box_in_green_when_on_target_and_red_when_lost() -> None:
    for ok, colour in ((True, OK_BGR), (False, LOST_BGR)):
        image = np.zeros((120, 160, 3), np.uint8)
        result = TrackResult(BoxPx(40, 30, 50, 40), 25.0, ok, (65.0, 50.0))
        out = draw_track(image, result, label=False)
        assert out is image
        assert tuple(int(v) for v in image[50, 40]) == colour  # left edge
        assert tuple(int(v) for v in image[30, 65]) == colour  # top edge
        assert image[40, 50].sum() == 0  # inside, away from the marker
        assert tuple(int(v) for v in image[50, 65]) == colour  # the peak marker


def test_draw_track_writes_the_psr_above_the_box() -> None:
    image = np.zeros((120, 160, 3), np.uint8)
    draw_track(image, TrackResult(BoxPx(40, 40, 50, 40), 25.0, True, (65.0, 60.0)))
    assert image[20:40, 40:100].any()


def test_draw_track_rejects_read_only_or_non_bgr_images() -> None:
    result = TrackResult(BoxPx(1, 1, 5, 5), 10.0, True, (3.0, 3.0))
    frozen = np.zeros((20, 20, 3), np.uint8)
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="writable"):
        draw_track(frozen, result)
    with pytest.raises(ValueError, match="BGR"):
        draw_track(np.zeros((20, 20), np.uint8), result)
    with pytest.raises(ValueError, match="BGR"):
        draw_track(np.zeros((20, 20, 3), np.float32), result)  # type: ignore[arg-type]
