"""sketchpilot's `Command` as a MAVLink body-velocity setpoint, and MAVLink's frames as
sketchpilot's.

A `Command` is four fractions in [-1, 1] in REP-103's body frame (x forward, y left,
z up, yaw counter-clockwise); MAVLink's SET_POSITION_TARGET_LOCAL_NED in
MAV_FRAME_BODY_NED is (forward, right, down) in m/s and a yaw rate in rad/s, clockwise
seen from above positive (FRD). The fractions are of the limits in `VelocityLimits`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.checks import check_positive
from sketchpilot.command import Command


@dataclass(frozen=True, slots=True)
class VelocityLimits:
    """What a full command asks for: horizontal speed (m/s, each of forward and
    sideways), vertical speed (m/s) and yaw rate (rad/s).

    Defaults suit flying indoors beside people: 1 m/s, 0.7 m/s and 60 deg/s, well
    under PX4's MPC_XY_VEL_MAX (12 m/s) and ArduPilot's WPNAV_SPEED defaults.
    """

    horizontal_m_s: float = 1.0
    vertical_m_s: float = 0.7
    yaw_rate_rad_s: float = math.radians(60.0)

    def __post_init__(self) -> None:
        check_positive("VelocityLimits.horizontal_m_s", self.horizontal_m_s, "m/s")
        check_positive("VelocityLimits.vertical_m_s", self.vertical_m_s, "m/s")
        check_positive("VelocityLimits.yaw_rate_rad_s", self.yaw_rate_rad_s, "rad/s")


@dataclass(frozen=True, slots=True)
class BodyVelocity:
    """A MAVLink body-frame velocity setpoint: forward, right, down (m/s), yaw rate
    (rad/s, clockwise seen from above)."""

    forward_m_s: float = 0.0
    right_m_s: float = 0.0
    down_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("forward_m_s", "right_m_s", "down_m_s", "yaw_rate_rad_s"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"BodyVelocity.{name} must be finite, got {getattr(self, name)}")


def command_to_body_velocity(command: Command, limits: VelocityLimits) -> BodyVelocity:
    """The setpoint for `command` (REP-103 fractions -> FRD m/s and rad/s).

    pitch > 0 (forward) is forward > 0; roll > 0 (left) is right < 0; vz > 0 (climb) is
    down < 0; yaw_rate > 0 (counter-clockwise) is a negative MAVLink yaw rate.
    """
    return BodyVelocity(
        forward_m_s=command.pitch * limits.horizontal_m_s,
        right_m_s=-command.roll * limits.horizontal_m_s,
        down_m_s=-command.vz * limits.vertical_m_s,
        yaw_rate_rad_s=-command.yaw_rate * limits.yaw_rate_rad_s,
    )


def body_velocity_to_command(velocity: BodyVelocity, limits: VelocityLimits) -> Command:
    """The inverse of `command_to_body_velocity`, clipped into [-1, 1]."""
    return Command.clamped(
        roll=-velocity.right_m_s / limits.horizontal_m_s,
        pitch=velocity.forward_m_s / limits.horizontal_m_s,
        vz=-velocity.down_m_s / limits.vertical_m_s,
        yaw_rate=-velocity.yaw_rate_rad_s / limits.yaw_rate_rad_s,
    )


def ned_to_body_flu(
    vn_m_s: float, ve_m_s: float, vd_m_s: float, heading_rad: float
) -> tuple[float, float, float]:
    """A NED velocity as body FLU (forward, left, up) for a heading (rad, clockwise
    from north, as MAVLink's yaw)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    forward = vn_m_s * c + ve_m_s * s
    right = -vn_m_s * s + ve_m_s * c
    return forward, -right, -vd_m_s


def body_to_ned(forward_m_s: float, right_m_s: float, heading_rad: float) -> tuple[float, float]:
    """A body (forward, right) velocity as (north, east) for a heading (rad, clockwise
    from north)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return forward_m_s * c - right_m_s * s, forward_m_s * s + right_m_s * c


def heading_from_yaw(yaw_rad: float) -> float:
    """MAVLink's yaw (clockwise from north) from REP-103's world yaw (counter-clockwise
    from east), wrapped to [-pi, pi)."""
    return math.remainder(math.pi / 2 - yaw_rad, 2 * math.pi)


def yaw_from_heading(heading_rad: float) -> float:
    """REP-103's world yaw from MAVLink's heading (the inverse of `heading_from_yaw`)."""
    return math.remainder(math.pi / 2 - heading_rad, 2 * math.pi)
