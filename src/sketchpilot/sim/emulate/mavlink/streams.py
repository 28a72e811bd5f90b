"""What an emulated PX4 or ArduPilot vehicle says about itself: the telemetry messages
built from the simulator's state, and the camera component's messages.

Pure builders: a `Physical` snapshot in, pymavlink messages out. Positions are NED
metres from home; the GPS position is home plus that offset (on a sphere of the
Earth's mean radius), with home at PX4 SITL's default (47.397742 N, 8.545594 E,
488 m) so that ground stations show a sensible map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.drone.api import DroneState
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.wire import MAV

HOME_LAT_DEG = 47.397742
HOME_LON_DEG = 8.545594
HOME_ALT_M = 488.0
_EARTH_RADIUS_M = 6_371_000.0

# SYS_STATUS sensor bits: gyro, accelerometer, magnetometer, GPS (MAV_SYS_STATUS_SENSOR).
SENSORS = 1 | 2 | 4 | 32
PREARM_CHECK = 0x10000000
GEOFENCE = 1 << 20
CAMERA_CAP_HAS_VIDEO_STREAM = 256
VIDEO_STREAM_TYPE_RTPUDP = 1
VIDEO_STREAM_STATUS_RUNNING = 1
VIDEO_STREAM_ENCODING_H264 = 1


@dataclass(frozen=True, slots=True)
class Physical:
    """The simulated vehicle now: NED position (m from home) and velocity (m/s),
    attitude (rad; MAVLink's signs: pitch nose up, heading clockwise from north),
    height above the floor (m), battery (0-100 %) and the simulator's DroneState."""

    state: DroneState = DroneState.LANDED
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    vn_m_s: float = 0.0
    ve_m_s: float = 0.0
    vd_m_s: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    heading_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    altitude_m: float = 0.0
    battery_pct: float = 100.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"Physical.{name} must be finite, got {value}")


def _lat_lon_e7(north_m: float, east_m: float) -> tuple[int, int]:
    lat = HOME_LAT_DEG + math.degrees(north_m / _EARTH_RADIUS_M)
    lon = HOME_LON_DEG + math.degrees(
        east_m / (_EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT_DEG)))
    )
    return round(lat * 1e7), round(lon * 1e7)


def heartbeat(flavour: wire.Flavour, armed: bool, custom_mode: int, in_air: bool) -> object:
    base = wire.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (wire.MAV_MODE_FLAG_SAFETY_ARMED * armed)
    status = wire.MAV_STATE_ACTIVE if in_air else wire.MAV_STATE_STANDBY
    return MAV.MAVLink_heartbeat_message(
        wire.MAV_TYPE_QUADROTOR, flavour.autopilot, base, custom_mode, status, 3
    )


def camera_heartbeat() -> object:
    return MAV.MAVLink_heartbeat_message(
        wire.MAV_TYPE_CAMERA, wire.MAV_AUTOPILOT_INVALID, 0, 0, wire.MAV_STATE_ACTIVE, 3
    )


def sys_status(p: Physical, armable: bool) -> object:
    health = SENSORS | GEOFENCE | (PREARM_CHECK if armable else 0)
    voltage_mv = round(1000 * (3.5 + 0.7 * p.battery_pct / 100) * 3)  # a 3-cell pack
    return MAV.MAVLink_sys_status_message(
        SENSORS | GEOFENCE | PREARM_CHECK,
        SENSORS | GEOFENCE | PREARM_CHECK,
        health,
        200,
        voltage_mv,
        -1,
        round(p.battery_pct),
        0,
        0,
        0,
        0,
        0,
        0,
    )


def battery_status(p: Physical) -> object:
    cell_mv = round(1000 * (3.5 + 0.7 * p.battery_pct / 100))
    voltages = [cell_mv] * 3 + [65535] * 7  # unused cells: UINT16_MAX
    return MAV.MAVLink_battery_status_message(
        0, 0, 0, 2500, voltages, -1, -1, -1, round(p.battery_pct)
    )


def extended_sys_state(landed_state: int) -> object:
    return MAV.MAVLink_extended_sys_state_message(0, landed_state)


def attitude(p: Physical, time_boot_ms: int) -> object:
    return MAV.MAVLink_attitude_message(
        time_boot_ms, p.roll_rad, p.pitch_rad, p.heading_rad, 0.0, 0.0, p.yaw_rate_rad_s
    )


def local_position(p: Physical, time_boot_ms: int) -> object:
    return MAV.MAVLink_local_position_ned_message(
        time_boot_ms, p.north_m, p.east_m, p.down_m, p.vn_m_s, p.ve_m_s, p.vd_m_s
    )


def global_position(p: Physical, time_boot_ms: int) -> object:
    lat, lon = _lat_lon_e7(p.north_m, p.east_m)
    heading_cdeg = round(math.degrees(p.heading_rad) % 360 * 100) % 36000
    return MAV.MAVLink_global_position_int_message(
        time_boot_ms,
        lat,
        lon,
        round((HOME_ALT_M - p.down_m) * 1000),
        round(p.altitude_m * 1000),
        round(p.vn_m_s * 100),
        round(p.ve_m_s * 100),
        round(p.vd_m_s * 100),
        heading_cdeg,
    )


def gps_raw(p: Physical, time_usec: int) -> object:
    lat, lon = _lat_lon_e7(p.north_m, p.east_m)
    speed_cm_s = round(math.hypot(p.vn_m_s, p.ve_m_s) * 100)
    return MAV.MAVLink_gps_raw_int_message(
        time_usec, 3, lat, lon, round((HOME_ALT_M - p.down_m) * 1000), 80, 120, speed_cm_s,
        65535, 12,
    )  # fmt: skip


def home_position() -> object:
    lat, lon = _lat_lon_e7(0.0, 0.0)
    return MAV.MAVLink_home_position_message(
        lat, lon, round(HOME_ALT_M * 1000), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
    )


def autopilot_version(flavour: wire.Flavour) -> object:
    caps = (
        MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | MAV.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MAV.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | MAV.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | (MAV.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE if flavour is wire.Flavour.PX4 else 0)
    )
    version = 0x010F00FF if flavour is wire.Flavour.PX4 else 0x04050700  # 1.15.0 / 4.5.7
    return MAV.MAVLink_autopilot_version_message(
        caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1
    )


def camera_information(width_px: int, height_px: int, time_boot_ms: int) -> object:
    vendor = list(b"sketchpilot".ljust(32, b"\0"))
    model = list(b"simulated front camera".ljust(32, b"\0"))
    return MAV.MAVLink_camera_information_message(
        time_boot_ms, vendor, model, 0, 0.0, 0.0, 0.0, width_px, height_px, 0,
        CAMERA_CAP_HAS_VIDEO_STREAM, 0, b"",
    )  # fmt: skip


def video_stream_information(
    port: int, width_px: int, height_px: int, fps: float, hfov_deg: float
) -> object:
    return MAV.MAVLink_video_stream_information_message(
        1, 1, VIDEO_STREAM_TYPE_RTPUDP, VIDEO_STREAM_STATUS_RUNNING, fps, width_px, height_px,
        1_000_000, 0, round(hfov_deg), b"front", f"udp://0.0.0.0:{port}".encode(),
        VIDEO_STREAM_ENCODING_H264,
    )  # fmt: skip


def statustext(severity: int, text: str) -> object:
    return MAV.MAVLink_statustext_message(severity, text.encode("utf-8")[:50])
