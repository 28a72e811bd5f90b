"""PdController: the paper's gains, the filtered derivative over real time, the clamp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.control.pd import PdController, PdGains


def test_default_gains_are_the_papers_quarter_and_quarter() -> None:
    gains = PdGains()
    assert (gains.kp, gains.kd) == (0.25, 0.25)


def test_first_update_is_purely_proportional() -> None:
    pd = PdController(PdGains(kp=0.5, kd=10.0))
    assert pd.update(0.2, dt_s=0.033) == pytest.approx(0.1)
    assert pd.derivative == 0.0


def test_constant_error_gives_constant_output_with_no_derivative_kick() -> None:
    pd = PdController()
    outputs = [pd.update(0.1, dt_s=0.033) for _ in range(20)]
    assert outputs == pytest.approx([0.025] * 20)


def test_derivative_is_taken_over_the_real_time_between_updates() -> None:
    # The same error step over a longer time must give a smaller derivative.
    fast, slow = PdController(PdGains(kp=0.0, kd=1.0)), PdController(PdGains(kp=0.0, kd=1.0))
    fast.update(0.0, 0.01)
    slow.update(0.0, 0.01)
    u_fast = fast.update(0.1, dt_s=0.02)
    u_slow = slow.update(0.1, dt_s=0.2)
    assert u_fast > 0 and u_slow > 0
    assert fast.derivative > slow.derivative


def test_filtered_derivative_converges_to_the_slope_of_a_ramp() -> None:
    pd = PdController(PdGains(kp=0.0, kd=1.0, derivative_cutoff_hz=2.0))
    slope_per_s = 0.3
    dt_s = 1 / 30
    for i in range(90):
        pd.update(slope_per_s * i * dt_s, dt_s)
    assert pd.derivative == pytest.approx(slope_per_s, rel=1e-3)


def test_filter_attenuates_frame_to_frame_jitter() -> None:
    # A box that jitters by +-1% of the image every frame at 30 fps: an unfiltered
    # derivative would be +-0.6 per second, enough to shake the drone.
    rng = np.random.default_rng(5)
    dt_s = 1 / 30
    pd = PdController(PdGains(kp=0.0, kd=1.0))
    raw, filtered = [], []
    previous = 0.0
    for _ in range(300):
        error = float(rng.normal(0.0, 0.01))
        filtered.append(pd.update(error, dt_s))
        raw.append((error - previous) / dt_s)
        previous = error
    assert np.std(filtered[10:]) < 0.35 * np.std(raw[10:])


def test_output_is_clamped_to_plus_minus_one() -> None:
    pd = PdController(PdGains(kp=100.0, kd=0.0))
    assert pd.update(0.5, 0.03) == 1.0
    assert pd.update(-0.5, 0.03) == -1.0


def test_a_long_gap_restarts_the_derivative_instead_of_jumping() -> None:
    pd = PdController(PdGains(kp=0.0, kd=1.0, max_gap_s=0.5))
    pd.update(0.0, 0.03)
    assert pd.update(0.4, dt_s=2.0) == 0.0


def test_reset_forgets_the_previous_error() -> None:
    pd = PdController(PdGains(kp=0.0, kd=1.0))
    pd.update(0.0, 0.03)
    pd.update(0.2, 0.03)
    pd.reset()
    assert pd.derivative == 0.0
    assert pd.update(0.4, 0.03) == 0.0


@pytest.mark.parametrize("dt_s", [0.0, -0.1, math.nan, math.inf])
def test_a_non_positive_or_non_finite_dt_is_refused(dt_s: float) -> None:
    with pytest.raises(ValueError, match="dt_s"):
        PdController().update(0.1, dt_s)


@pytest.mark.parametrize("error", [math.nan, math.inf, -math.inf])
def test_a_non_finite_error_is_refused(error: float) -> None:
    with pytest.raises(ValueError, match="error"):
        PdController().update(error, 0.03)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"kp": -0.1},
        {"kd": -1.0},
        {"kp": math.nan},
        {"derivative_cutoff_hz": 0.0},
        {"max_gap_s": 0.0},
    ],
)
def test_bad_gains_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        PdGains(**kwargs)


@given(
    st.lists(
        st.tuples(st.floats(-1e6, 1e6, allow_nan=False), st.floats(1e-4, 10.0, allow_nan=False)),
        min_size=1,
        max_size=50,
    )
)
def test_output_always_lies_in_the_command_range(steps: list[tuple[float, float]]) -> None:
    pd = PdController(PdGains(kp=3.0, kd=3.0))
    for error, dt_s in steps:
        u = pd.update(error, dt_s)
        assert -1.0 <= u <= 1.0
