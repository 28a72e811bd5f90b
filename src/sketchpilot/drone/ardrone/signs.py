"""The one mapping between sketchpilot's signs and the AR.Drone's, both ways.

sketchpilot's `Command` and `Telemetry` use REP-103 (body x forward, y left, z up; yaw
counter-clockwise positive). The AR.Drone's PCMD and navdata use x forward, y right,
z down (SDK ardrone_api.h, and the signs ardrone_autonomy applies for ROS):

============ ======================== ==========================================
sketchpilot  AR.Drone wire            why
============ ======================== ==========================================
roll  (+ left)   PCMD roll  = -roll       PCMD roll > 0 banks right
pitch (+ fwd)    PCMD pitch = -pitch      PCMD pitch < 0 is nose down: forward
vz    (+ up)     PCMD gaz   = +vz         gaz > 0 climbs
yaw_rate (+ ccw) PCMD yaw   = -yaw_rate   PCMD yaw > 0 turns clockwise
roll_rad         phi                      both right-wing-down positive
pitch_rad (nose down +)  -theta           theta is nose-up positive
yaw_rad (ccw +)  -psi                     psi is clockwise positive
vx_m_s           vx                       forward in both
vy_m_s (+ left)  -vy                      navdata vy is to the right
vz_m_s (+ up)    -vz                      navdata vz is down
============ ======================== ==========================================

PCMD's progressive flag is set whenever any axis is non-zero; the zero command is
sent with the flag clear, which tells the drone to hover on its own (holding position
with its bottom camera) instead of merely levelling.
"""

from __future__ import annotations

import math

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.ardrone.at import PCMD_PROGRESSIVE, Pcmd
from sketchpilot.drone.ardrone.navdata import (
    ArdroneState,
    CtrlState,
    Demo,
    FieldValue,
    NavdataOption,
)


def _neg(value: float) -> float:
    # -0.0 would encode as 0x80000000; keep zeros positive.
    return -value if value else 0.0


def command_to_pcmd(command: Command) -> Pcmd:
    """The PCMD that flies `command` (hover flag when the command is zero)."""
    if command.is_hover:
        return Pcmd.hover()
    return Pcmd(
        PCMD_PROGRESSIVE,
        roll=_neg(command.roll),
        pitch=_neg(command.pitch),
        gaz=command.vz,
        yaw=_neg(command.yaw_rate),
    )


def pcmd_to_command(pcmd: Pcmd) -> Command:
    """The `Command` a PCMD asks for (zero without the progressive flag)."""
    if not pcmd.progressive:
        return Command.hover()
    return Command(
        roll=_neg(pcmd.roll), pitch=_neg(pcmd.pitch), vz=pcmd.gaz, yaw_rate=_neg(pcmd.yaw)
    )


def drone_state(state: ArdroneState, demo: Demo | None) -> DroneState:
    """What the drone is doing, from the header bits and the demo control state."""
    if ArdroneState.EMERGENCY in state:
        return DroneState.EMERGENCY
    major = demo.major if demo is not None else None
    if major is None:
        return DroneState.FLYING if ArdroneState.FLY in state else DroneState.LANDED
    return _BY_MAJOR[major]


_BY_MAJOR = {
    CtrlState.DEFAULT: DroneState.LANDED,
    CtrlState.INIT: DroneState.LANDED,
    CtrlState.LANDED: DroneState.LANDED,
    CtrlState.FLYING: DroneState.FLYING,
    CtrlState.HOVERING: DroneState.HOVERING,
    CtrlState.TEST: DroneState.LANDED,
    CtrlState.TRANS_TAKEOFF: DroneState.TAKING_OFF,
    CtrlState.TRANS_GOTOFIX: DroneState.FLYING,
    CtrlState.TRANS_LANDING: DroneState.LANDING,
    CtrlState.TRANS_LOOPING: DroneState.FLYING,
}

_MAJOR_BY_STATE = {
    DroneState.LANDED: CtrlState.LANDED,
    DroneState.TAKING_OFF: CtrlState.TRANS_TAKEOFF,
    DroneState.FLYING: CtrlState.FLYING,
    DroneState.HOVERING: CtrlState.HOVERING,
    DroneState.LANDING: CtrlState.TRANS_LANDING,
    # After a crash or a motor cut-out the AR.Drone reports itself landed, with the
    # emergency bit set in the header.
    DroneState.CRASHED: CtrlState.LANDED,
    DroneState.EMERGENCY: CtrlState.LANDED,
}


def ctrl_state_for(state: DroneState) -> CtrlState:
    """The demo option's major state that reports `state`."""
    return _MAJOR_BY_STATE[state]


def telemetry_from_demo(demo: Demo, state: ArdroneState, time_s: float) -> Telemetry:
    """sketchpilot telemetry from the demo option (signs as in the module table)."""
    return Telemetry(
        time_s=time_s,
        state=drone_state(state, demo),
        battery_pct=float(min(demo.battery_pct, 100)),
        altitude_m=demo.altitude_m,
        roll_rad=demo.phi_rad,
        pitch_rad=_neg(demo.theta_rad),
        yaw_rad=_neg(demo.psi_rad),
        vx_m_s=demo.vx_m_s,
        vy_m_s=_neg(demo.vy_m_s),
        vz_m_s=_neg(demo.vz_m_s),
    )


def demo_from_telemetry(telemetry: Telemetry, *, num_frames: int = 0) -> Demo:
    """The demo option that reports `telemetry` (the inverse of `telemetry_from_demo`)."""
    return Demo(
        ctrl_state=int(ctrl_state_for(telemetry.state)),
        ctrl_minor=0,
        battery_pct=max(0, min(100, round(telemetry.battery_pct))),
        theta_rad=_neg(telemetry.pitch_rad),
        phi_rad=telemetry.roll_rad,
        psi_rad=_neg(telemetry.yaw_rad),
        altitude_m=telemetry.altitude_m,
        vx_m_s=telemetry.vx_m_s,
        vy_m_s=_neg(telemetry.vy_m_s),
        vz_m_s=_neg(telemetry.vz_m_s),
        num_frames=num_frames & 0xFFFFFFFF,
    )


_ZERO_OPTIONS = {tag: NavdataOption.from_fields(tag) for tag in range(28)}


def sim_option(tag: int, demo: Demo, telemetry: Telemetry, elapsed_s: float) -> NavdataOption:
    """Navdata option `tag` (0-27, not 0) as an emulated drone fills it from telemetry and
    `demo` (time since boot, battery voltage, Euler angles, altitude); zeros for the
    options the simulator has no data for."""
    if tag == 1:
        seconds = int(elapsed_s) & 0x7FF
        micros = int((elapsed_s % 1.0) * 1e6) & 0x1FFFFF
        return NavdataOption.from_fields(1, {"time": (seconds << 21) | micros})
    if tag == 2:
        # A 3-cell battery: about 12.5 V full, 10.5 V empty.
        vbat_mv = round(10500 + 20 * max(0.0, min(100.0, telemetry.battery_pct)))
        return NavdataOption.from_fields(2, {"vbat_raw": vbat_mv})
    if tag == 5:
        theta, phi = math.degrees(demo.theta_rad), math.degrees(demo.phi_rad)
        return NavdataOption.from_fields(5, {"theta_a": theta * 1000, "phi_a": phi * 1000})
    if tag == 10:
        altitude_mm = round(demo.altitude_m * 1000)
        values: dict[str, FieldValue] = {
            "altitude_vision": altitude_mm,
            "altitude_raw": altitude_mm,
            "altitude_vz": -demo.vz_m_s * 1000,
        }
        return NavdataOption.from_fields(10, values)
    return _ZERO_OPTIONS[tag]
