"""The stroke-to-command mapping, against the vectors shared with the page's sketch.js."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.command import AXES
from sketchpilot.sketch import (
    DIRECTIONS,
    Pad,
    SketchParams,
    snap_direction,
    stroke_command,
)

VECTORS: dict[str, Any] = json.loads(
    (Path(__file__).parent.parent / "fixtures" / "web" / "sketch_vectors.json").read_text()
)
coords = st.floats(min_value=-2.0, max_value=3.0, allow_nan=False)
limits = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)


@pytest.mark.parametrize("case", VECTORS["cases"], ids=lambda c: c["name"])
def test_stroke_matches_the_shared_vector(case: dict[str, Any]) -> None:
    params = SketchParams(dead_zone=VECTORS["dead_zone"])
    command = stroke_command(
        Pad(case["pad"]), tuple(case["start"]), tuple(case["end"]), case["speed_limit"], params
    )
    for axis in AXES:
        assert getattr(command, axis) == pytest.approx(case["expect"][axis], abs=1e-9), axis
    if case["direction"] is not None:
        dx = case["end"][0] - case["start"][0]
        dy = case["end"][1] - case["start"][1]
        assert snap_direction(dx, dy) == case["direction"]


@pytest.mark.parametrize("case", VECTORS["errors"], ids=lambda c: c["name"])
def test_bad_stroke_is_refused_with_value_error(case: dict[str, Any]) -> None:
    with pytest.raises(ValueError):
        stroke_command(Pad(case["pad"]), case["start"], case["end"], case["speed_limit"])


def test_nan_point_is_refused() -> None:
    with pytest.raises(ValueError, match="finite"):
        stroke_command(Pad.TRANSLATE, (0.5, 0.5), (math.nan, 0.2), 1.0)


def test_dead_zone_outside_its_range_is_refused() -> None:
    with pytest.raises(ValueError, match="dead_zone"):
        SketchParams(dead_zone=0.7)


@given(coords, coords, coords, coords, limits)
def test_translate_speed_never_exceeds_the_limit_and_leaves_other_axes_alone(
    x0: float, y0: float, x1: float, y1: float, limit: float
) -> None:
    command = stroke_command(Pad.TRANSLATE, (x0, y0), (x1, y1), limit)
    assert math.hypot(command.roll, command.pitch) <= limit + 1e-12
    assert command.vz == 0.0 and command.yaw_rate == 0.0


@given(coords, coords, coords, coords, limits)
def test_translate_direction_is_one_of_eight(
    x0: float, y0: float, x1: float, y1: float, limit: float
) -> None:
    command = stroke_command(Pad.TRANSLATE, (x0, y0), (x1, y1), limit)
    speed = math.hypot(command.roll, command.pitch)
    if speed > 0:
        unit = (-command.roll / speed, command.pitch / speed)
        assert min(math.dist(unit, d) for d in DIRECTIONS) < 1e-9


@given(coords, coords, coords, coords, limits)
def test_strips_only_command_their_own_axis(
    x0: float, y0: float, x1: float, y1: float, limit: float
) -> None:
    yaw = stroke_command(Pad.YAW, (x0, y0), (x1, y1), limit)
    altitude = stroke_command(Pad.ALTITUDE, (x0, y0), (x1, y1), limit)
    assert (yaw.roll, yaw.pitch, yaw.vz) == (0.0, 0.0, 0.0)
    assert (altitude.roll, altitude.pitch, altitude.yaw_rate) == (0.0, 0.0, 0.0)
    assert abs(yaw.yaw_rate) <= limit and abs(altitude.vz) <= limit


def test_each_pad_names_its_axes() -> None:
    assert Pad.TRANSLATE.axes == {"roll", "pitch"}
    assert Pad.YAW.axes == {"yaw_rate"}
    assert Pad.ALTITUDE.axes == {"vz"}
