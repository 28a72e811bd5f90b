"""What the Tello emulator puts on the wire: the state for a simulator sample, and
keyframes cut the way a Tello sends them (pure)."""

from __future__ import annotations

import math

from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.tello.state import STANDARD_GRAVITY_M_S2, TelloState
from sketchpilot.drone.tello.video import NAL_PPS, NAL_SPS, nal_type, nal_units
from sketchpilot.geometry import wrap_angle_rad
from sketchpilot.sim.truth import GroundTruth


def split_parameter_sets(access_unit: bytes) -> list[bytes]:
    """Leading SPS and PPS NAL units as pieces of their own, then the rest.

    A Tello sends them in short datagrams (8 and 13 bytes) before each keyframe.
    """
    units = nal_units(access_unit)
    count = 0
    while count < len(units) - 1 and nal_type(units[count]) in (NAL_SPS, NAL_PPS):
        count += 1
    rest = b"".join(units[count:])
    return [*units[:count], rest] if rest else units[:count]


def state_from_telemetry(
    telemetry: Telemetry | None, truth: GroundTruth | None, motor_time_s: float
) -> TelloState:
    """The Tello state (FRD) for a simulator telemetry sample (FLU)."""
    if telemetry is None:
        return TelloState(0.0, 0.0, 0.0, 0.0, 100.0, tof_m=0.1, agz_m_s2=-STANDARD_GRAVITY_M_S2)
    airborne = telemetry.state.airborne or telemetry.state is DroneState.LANDING
    height_m = telemetry.altitude_m if airborne else 0.0
    floor_z_m = truth.pose.z_m if truth is not None else height_m
    # The accelerometer of a drone not accelerating reads the specific force -g, in FRD
    # body axes: g (sin pitch, -sin roll cos pitch, -cos roll cos pitch), pitch nose-up.
    g = STANDARD_GRAVITY_M_S2
    pitch_frd, roll = -telemetry.pitch_rad, telemetry.roll_rad
    return TelloState(
        pitch_rad=pitch_frd,
        roll_rad=roll,
        yaw_rad=wrap_angle_rad(-telemetry.yaw_rad),
        height_m=height_m,
        battery_pct=min(100.0, max(0.0, telemetry.battery_pct)),
        vgx_m_s=telemetry.vx_m_s,
        vgy_m_s=-telemetry.vy_m_s,
        vgz_m_s=-telemetry.vz_m_s,
        templ_c=60.0,
        temph_c=63.0,
        # The downward sensor reads 10 cm at rest on the ground (its minimum).
        tof_m=max(0.1, height_m + 0.1) if airborne else 0.1,
        baro_m=100.0 + floor_z_m,
        motor_time_s=motor_time_s,
        agx_m_s2=g * math.sin(pitch_frd),
        agy_m_s2=-g * math.sin(roll) * math.cos(pitch_frd),
        agz_m_s2=-g * math.cos(roll) * math.cos(pitch_frd),
    )


def parse_ints(words: list[str], count: int) -> list[int] | None:
    if len(words) != count:
        return None
    try:
        return [int(w) for w in words]
    except ValueError:
        return None
