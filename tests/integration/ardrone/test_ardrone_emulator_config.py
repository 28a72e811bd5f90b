"""The emulator's configuration and limits (no sockets, no simulator)."""

from __future__ import annotations

import math

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.drone.ardrone.peer import Limits
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import CommandRejected
from sketchpilot.sim.emulate.ardrone import ArdroneEmulator, EmulatorConfig, limits_of


@pytest.mark.parametrize(
    "changes",
    [
        {"host": ""},
        {"port_base": 70000},
        {"port_base": -1},
        {"navdata_rate_hz": 0.0},
        {"full_navdata_rate_hz": 1000.0},
        {"control_rate_hz": math.inf},
        {"link_timeout_s": -2.0},
        {"keyframe_interval": 0},
    ],
)
def test_bad_emulator_settings_are_refused(changes: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        EmulatorConfig(**changes)  # type: ignore[arg-type]


def test_the_simulators_maxima_scale_the_wire_commands() -> None:
    sim = SimDrone(clock=WallClock(), paced=True)  # not started: only its config is read
    limits = limits_of(sim)
    airframe = sim.config.airframe
    assert limits.euler_angle_max_rad == pytest.approx(math.radians(airframe.max_tilt_deg))
    assert limits.vz_max_m_s == airframe.max_vz_m_s
    assert limits.yaw_rate_max_rad_s == pytest.approx(math.radians(airframe.max_yaw_rate_deg_s))
    emulator = ArdroneEmulator(sim, clock=WallClock(), limits=Limits(0.4, 1.4, 3.49))
    with pytest.raises(CommandRejected, match="not started"):
        _ = emulator.ports
