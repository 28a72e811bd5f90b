from __future__ import annotations

import math

import pytest

from sketchpilot.checks import check_positive


@pytest.mark.parametrize("bad", [0, -1.5, math.nan, math.inf, "2", None, True])
def test_check_positive_refuses_everything_but_a_finite_number_above_zero(bad: object) -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        check_positive("rate_hz", bad)


def test_check_positive_accepts_a_positive_number_and_names_the_unit() -> None:
    check_positive("timeout_s", 0.25)
    with pytest.raises(ValueError, match="a positive number of seconds, got -2"):
        check_positive("timeout_s", -2, "seconds")
