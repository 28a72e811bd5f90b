"""The pure flight model: states, command response, expiry and battery (no physics)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState
from sketchpilot.errors import CommandRejected
from sketchpilot.sim.config import AirframeParams
from sketchpilot.sim.dynamics import FlightModel

ZERO = np.zeros(3)
DT = 0.005


def hovering_model(yaw_rad: float = 0.0) -> FlightModel:
    model = FlightModel(AirframeParams.load())
    model.reset(yaw_rad, airborne_z_m=1.0)
    return model


def step(model: FlightModel, now_s: float, n: int = 1) -> tuple[float, float, float]:
    force = (0.0, 0.0, 0.0)
    for i in range(n):
        act = model.step(
            np.array([0.0, 0.0, 1.0]), ZERO, touching_ground=False, now_s=now_s + i * DT, dt_s=DT
        )
        force = act.force_n
    return force


def test_a_landed_drone_keeps_its_motors_off_whatever_it_is_sent() -> None:
    model = FlightModel(AirframeParams.load())
    model.command(Command(pitch=1.0, vz=1.0), now_s=0.0)
    act = model.step(ZERO, ZERO, touching_ground=True, now_s=0.0, dt_s=DT)
    assert not act.motors_on
    assert act.force_n == (0.0, 0.0, 0.0)
    assert model.state is DroneState.LANDED


def test_take_off_is_rejected_while_crashed_or_in_emergency() -> None:
    model = hovering_model()
    model.crash()
    with pytest.raises(CommandRejected, match="crashed"):
        model.takeoff(0.0)
    model.reset(0.0)
    model.emergency()
    with pytest.raises(CommandRejected, match="emergency"):
        model.takeoff(0.0)


def test_positive_pitch_pushes_forward_along_the_heading() -> None:
    # Facing north (yaw 90 deg): forward is +y in the world.
    model = hovering_model(math.pi / 2)
    model.command(Command(pitch=1.0), now_s=0.0)
    fx, fy, _ = step(model, 0.0, n=100)
    assert fy > 0.5 and abs(fx) < 1e-6
    tau = AirframeParams.load().tilt_lag_s
    assert model.pitch_rad == pytest.approx(math.radians(12) * (1 - math.exp(-0.5 / tau)))
    assert model.state is DroneState.FLYING


def test_positive_roll_pushes_left_with_a_negative_roll_angle() -> None:
    model = hovering_model(0.0)
    model.command(Command(roll=1.0), now_s=0.0)
    fx, fy, _ = step(model, 0.0, n=100)
    assert fy > 0.5 and abs(fx) < 1e-6
    assert model.roll_rad < 0


def test_tilt_follows_the_command_with_the_configured_lag() -> None:
    model = hovering_model()
    model.command(Command(pitch=1.0), now_s=0.0)
    tau = AirframeParams.load().tilt_lag_s
    step(model, 0.0, n=round(tau / DT))
    # One time constant: 1 - 1/e of the way there.
    assert model.pitch_rad == pytest.approx(math.radians(12) * (1 - math.exp(-1)), rel=0.02)


def test_a_command_not_refreshed_expires_into_hover() -> None:
    model = hovering_model()
    model.command(Command(pitch=0.5, yaw_rate=0.5), now_s=0.0)
    timeout = AirframeParams.load().command_timeout_s
    assert model.effective_command(timeout * 0.9) == Command(pitch=0.5, yaw_rate=0.5)
    assert model.effective_command(timeout * 1.1).is_hover
    step(model, timeout * 1.1, n=400)
    assert model.state is DroneState.HOVERING
    assert abs(model.pitch_rad) < 1e-3 and abs(model.yaw_rate_rad_s) < 1e-3


def test_the_battery_drains_over_its_life_and_an_empty_battery_lands() -> None:
    air = dataclasses.replace(AirframeParams.load(), battery_life_s=1.0)
    model = FlightModel(air)
    model.reset(0.0, airborne_z_m=1.0)
    step(model, 0.0, n=100)  # half the life
    assert model.battery_pct == pytest.approx(50.0, abs=0.6)
    step(model, 0.5, n=101)
    assert model.battery_pct == 0.0
    assert model.state is DroneState.LANDING
    model.step(ZERO, ZERO, touching_ground=True, now_s=2.0, dt_s=DT)
    assert model.state is DroneState.LANDED
    with pytest.raises(CommandRejected, match="battery"):
        model.takeoff(0.0)


def test_sending_something_that_is_not_a_command_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="Command"):
        hovering_model().command((0.0, 1.0, 0.0, 0.0), now_s=0.0)  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(*(st.floats(-1.0, 1.0) for _ in range(4)), st.integers(1, 80)),
        min_size=1,
        max_size=8,
    )
)
def test_no_command_sequence_exceeds_the_configured_maxima(
    legs: list[tuple[float, float, float, float, int]],
) -> None:
    air = AirframeParams.load()
    model = hovering_model()
    now = 0.0
    vel = np.zeros(3)
    for roll, pitch, vz, yaw_rate, steps in legs:
        model.command(Command(roll, pitch, vz, yaw_rate), now_s=now)
        for _ in range(steps):
            vel[0] = math.sin(now)  # some motion, so the hover loop has work to do
            act = model.step(np.array([now, 0.0, 1.0]), vel, touching_ground=False,
                             now_s=now, dt_s=DT)  # fmt: skip
            now += DT
            assert abs(act.roll_rad) <= math.radians(air.max_tilt_deg) + 1e-9
            assert abs(act.pitch_rad) <= math.radians(air.max_tilt_deg) + 1e-9
            assert abs(act.yaw_rate_rad_s) <= math.radians(air.max_yaw_rate_deg_s) + 1e-9
            assert all(math.isfinite(f) for f in act.force_n)
            assert -math.pi <= act.yaw_rad < math.pi
