from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.command import Command, PartialCommand


def test_hover_is_all_zero() -> None:
    assert Command.hover().as_tuple() == (0.0, 0.0, 0.0, 0.0)
    assert Command.hover().is_hover


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1.01, -1.5, "0.5", None, True])
@pytest.mark.parametrize("axis", ["roll", "pitch", "vz", "yaw_rate"])
def test_construction_rejects_non_finite_and_out_of_range_values(axis: str, bad: object) -> None:
    with pytest.raises(ValueError, match=axis):
        Command(**{axis: bad})  # type: ignore[arg-type]


def test_clamped_clips_into_range_but_still_rejects_nan() -> None:
    cmd = Command.clamped(roll=3.0, pitch=-7.0, vz=0.25, yaw_rate=math.inf)
    assert cmd.as_tuple() == (1.0, -1.0, 0.25, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        Command.clamped(vz=math.nan)


def test_replace_changes_only_the_named_axis_and_validates() -> None:
    cmd = Command(pitch=0.5).replace(yaw_rate=-0.2)
    assert cmd == Command(pitch=0.5, yaw_rate=-0.2)
    with pytest.raises(ValueError):
        cmd.replace(vz=2.0)
    with pytest.raises(ValueError, match="unknown"):
        cmd.replace(thrust=0.1)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_clamped_always_gives_a_valid_command_or_value_error(value: float) -> None:
    try:
        cmd = Command.clamped(roll=value)
    except ValueError:
        assert math.isnan(value)
    else:
        assert -1.0 <= cmd.roll <= 1.0


def test_partial_command_overrides_only_its_own_axes() -> None:
    base = Command(roll=0.1, pitch=0.2, vz=0.3, yaw_rate=0.4)
    merged = PartialCommand(vz=-0.5, yaw_rate=0.0).over(base)
    assert merged == Command(roll=0.1, pitch=0.2, vz=-0.5, yaw_rate=0.0)


def test_partial_command_validates_the_axes_it_has() -> None:
    with pytest.raises(ValueError, match="yaw_rate"):
        PartialCommand(yaw_rate=math.nan)
