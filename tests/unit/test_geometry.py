from __future__ import annotations

import math

import pytest

from sketchpilot.geometry import BoxPx, wrap_angle_rad


def test_box_from_corners_and_centre_agree() -> None:
    box = BoxPx.from_corners(10, 20, 50, 80)
    assert (box.x, box.y, box.w, box.h) == (10, 20, 40, 60)
    assert (box.cx, box.cy) == (30, 50)
    assert BoxPx.from_center(30, 50, 40, 60) == box


@pytest.mark.parametrize("w,h", [(0, 5), (5, 0), (-1, 5)])
def test_box_rejects_empty_or_negative_size(w: float, h: float) -> None:
    with pytest.raises(ValueError, match="positive"):
        BoxPx(0, 0, w, h)


def test_box_rejects_nan() -> None:
    with pytest.raises(ValueError, match="finite"):
        BoxPx(math.nan, 0, 1, 1)


def test_iou_of_identical_disjoint_and_half_overlapping_boxes() -> None:
    a = BoxPx(0, 0, 10, 10)
    assert a.iou(a) == 1.0
    assert a.iou(BoxPx(20, 20, 5, 5)) == 0.0
    assert a.iou(BoxPx(5, 0, 10, 10)) == pytest.approx(50 / 150)


def test_clipped_keeps_the_inside_part_or_none() -> None:
    assert BoxPx(-5, -5, 10, 10).clipped(100, 100) == BoxPx(0, 0, 5, 5)
    assert BoxPx(200, 0, 10, 10).clipped(100, 100) is None
    assert not BoxPx(95, 0, 10, 10).inside(100, 100)


def test_wrap_angle() -> None:
    assert wrap_angle_rad(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle_rad(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
