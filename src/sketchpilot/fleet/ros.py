"""ROS 2 Humble messages in CDR, as the fleet's topics carry them (pure).

Every payload is the DDS serialized sample with its 4-byte encapsulation header
(`00 01 00 00`: CDR little-endian), which is what zenoh-bridge-ros2dds forwards to and
from ROS 2; the messages are rosbags' ROS 2 Humble types. Units follow REP-103 and
REP-105: metres, radians, body frame x forward, y left, z up; the odometry frame is
`odom`, the drone's `base_link`, the camera's `camera`.

Decoding is strict where the node acts on the input (`decode_twist`, `decode_empty`):
a payload over its size limit, one that is not valid CDR for its type, or a Twist with
a value that is not finite raises `BadMessage`, and the caller drops it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from sketchpilot.command import Command
from sketchpilot.drone.api import CameraInfo, Telemetry
from sketchpilot.errors import MalformedPacket
from sketchpilot.geometry import BoxPx
from sketchpilot.web.video import encode_jpeg

# Commands are a few dozen bytes (Twist: 52, Empty: 5); anything far bigger is not one.
MAX_COMMAND_BYTES = 256
# The camera's JPEG stays within one Zenoh batch (64 KiB less headers): larger
# messages are fragmented, and fragments are lost under the DROP congestion control.
MAX_JPEG_BYTES = 60_000
# What a ground station accepts as the state text (JSON) of one node.
MAX_STATE_BYTES = 64_000
# ROS covariance convention: -1 in the first element means "not measured".
# sensor_msgs/BatteryState constants.
_DISCHARGING, _HEALTH_UNKNOWN, _LIPO = 2, 0, 3
_UNKNOWN = np.array([-1.0] + [0.0] * 8, dtype=np.float64)

TWIST = "geometry_msgs/msg/Twist"
EMPTY = "std_msgs/msg/Empty"
STRING = "std_msgs/msg/String"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
ODOMETRY = "nav_msgs/msg/Odometry"
IMU = "sensor_msgs/msg/Imu"
BATTERY = "sensor_msgs/msg/BatteryState"
ROI = "sensor_msgs/msg/RegionOfInterest"


class BadMessage(MalformedPacket):
    """A bus payload that is not a valid message of its topic's type."""


@dataclass(frozen=True, slots=True)
class OdomPose:
    """The drone's pose in the odom frame: metres and radians (yaw CCW from +x)."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float


def quaternion(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, ...]:
    """(x, y, z, w) of the rotation yaw about z, then pitch about y, then roll about x."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def yaw_of(x: float, y: float, z: float, w: float) -> float:
    """The yaw (rad, CCW about z) of a quaternion (x, y, z, w)."""
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class RosCodec:
    """Encoders for what a node publishes, decoders for what it obeys (see the module)."""

    def __init__(self) -> None:
        self._ts = get_typestore(Stores.ROS2_HUMBLE)
        self._t = self._ts.types

    # --- common -------------------------------------------------------------------

    def _encode(self, message: Any, typename: str) -> bytes:
        return bytes(self._ts.serialize_cdr(message, typename))

    def decode(self, raw: bytes, typename: str, limit_bytes: int) -> Any:
        """Any message of `typename` from CDR bytes.

        Raises:
            BadMessage: over `limit_bytes`, or not valid CDR for the type.
        """
        if len(raw) > limit_bytes:
            raise BadMessage(f"a {typename} of {len(raw)} bytes is over {limit_bytes}")
        try:
            return self._ts.deserialize_cdr(raw, typename)
        except (SerdeError, ValueError, IndexError, TypeError, AssertionError) as exc:
            raise BadMessage(f"not a valid {typename}: {exc}") from None

    def _header(self, stamp_ns: int, frame_id: str) -> Any:
        time = self._t["builtin_interfaces/msg/Time"](
            sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
        )
        return self._t["std_msgs/msg/Header"](stamp=time, frame_id=frame_id)

    # --- published by the node ----------------------------------------------------

    def encode_image(self, jpeg: bytes, stamp_ns: int, frame_id: str = "camera") -> bytes:
        """A sensor_msgs/CompressedImage holding `jpeg` (format "jpeg")."""
        data = np.frombuffer(jpeg, dtype=np.uint8)
        message = self._t[COMPRESSED_IMAGE](
            header=self._header(stamp_ns, frame_id), format="jpeg", data=data
        )
        return self._encode(message, COMPRESSED_IMAGE)

    def decode_image(self, raw: bytes) -> tuple[int, bytes]:
        """(stamp in ns, JPEG bytes) of a CompressedImage.

        Raises:
            BadMessage: not a CompressedImage, or not JPEG.
        """
        message = self.decode(raw, COMPRESSED_IMAGE, MAX_JPEG_BYTES + 1024)
        if "jpeg" not in str(message.format).lower():
            raise BadMessage(f"the image is {message.format!r}, not jpeg")
        stamp = message.header.stamp
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec), bytes(message.data)

    def encode_camera_info(self, camera: CameraInfo, stamp_ns: int) -> bytes:
        """A sensor_msgs/CameraInfo of the ideal pinhole camera (no distortion)."""
        f = camera.focal_px
        cx, cy = camera.width_px / 2, camera.height_px / 2
        k = np.array([f, 0, cx, 0, f, cy, 0, 0, 1], dtype=np.float64)
        r = np.array([1, 0, 0, 0, 1, 0, 0, 0, 1], dtype=np.float64)
        p = np.array([f, 0, cx, 0, 0, f, cy, 0, 0, 0, 1, 0], dtype=np.float64)
        roi = self._t[ROI](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        message = self._t[CAMERA_INFO](
            header=self._header(stamp_ns, "camera"),
            height=camera.height_px,
            width=camera.width_px,
            distortion_model="plumb_bob",
            d=np.zeros(5, dtype=np.float64),
            k=k,
            r=r,
            p=p,
            binning_x=0,
            binning_y=0,
            roi=roi,
        )
        return self._encode(message, CAMERA_INFO)

    def encode_odometry(self, pose: OdomPose, telemetry: Telemetry, stamp_ns: int) -> bytes:
        """A nav_msgs/Odometry: `pose` in odom, the body-frame velocity in base_link."""
        v3 = self._t["geometry_msgs/msg/Vector3"]
        qx, qy, qz, qw = quaternion(telemetry.roll_rad, telemetry.pitch_rad, pose.yaw_rad)
        covariance = np.zeros(36, dtype=np.float64)
        message = self._t[ODOMETRY](
            header=self._header(stamp_ns, "odom"),
            child_frame_id="base_link",
            pose=self._t["geometry_msgs/msg/PoseWithCovariance"](
                pose=self._t["geometry_msgs/msg/Pose"](
                    position=self._t["geometry_msgs/msg/Point"](x=pose.x_m, y=pose.y_m, z=pose.z_m),
                    orientation=self._t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
                ),
                covariance=covariance,
            ),
            twist=self._t["geometry_msgs/msg/TwistWithCovariance"](
                twist=self._t["geometry_msgs/msg/Twist"](
                    linear=v3(x=telemetry.vx_m_s, y=telemetry.vy_m_s, z=telemetry.vz_m_s),
                    angular=v3(x=0.0, y=0.0, z=0.0),
                ),
                covariance=covariance.copy(),
            ),
        )
        return self._encode(message, ODOMETRY)

    def decode_odometry(self, raw: bytes) -> tuple[OdomPose, tuple[float, float, float]]:
        """(pose, body velocity m/s) of an Odometry.

        Raises:
            BadMessage: not an Odometry.
        """
        message = self.decode(raw, ODOMETRY, 4096)
        p, q = message.pose.pose.position, message.pose.pose.orientation
        v = message.twist.twist.linear
        pose = OdomPose(float(p.x), float(p.y), float(p.z), yaw_of(q.x, q.y, q.z, q.w))
        return pose, (float(v.x), float(v.y), float(v.z))

    def encode_imu(self, telemetry: Telemetry, stamp_ns: int) -> bytes:
        """A sensor_msgs/Imu with the attitude only (rates and accelerations unknown)."""
        qx, qy, qz, qw = quaternion(telemetry.roll_rad, telemetry.pitch_rad, telemetry.yaw_rad)
        v3 = self._t["geometry_msgs/msg/Vector3"]
        message = self._t[IMU](
            header=self._header(stamp_ns, "base_link"),
            orientation=self._t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
            orientation_covariance=np.zeros(9, dtype=np.float64),
            angular_velocity=v3(x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=_UNKNOWN.copy(),
            linear_acceleration=v3(x=0.0, y=0.0, z=0.0),
            linear_acceleration_covariance=_UNKNOWN.copy(),
        )
        return self._encode(message, IMU)

    def encode_battery(self, battery_pct: float, stamp_ns: int) -> bytes:
        """A sensor_msgs/BatteryState: `percentage` is 0-1, as the message defines it."""
        battery = self._t[BATTERY]
        nan = float("nan")
        message = battery(
            header=self._header(stamp_ns, "base_link"),
            voltage=nan,
            temperature=nan,
            current=nan,
            charge=nan,
            capacity=nan,
            design_capacity=nan,
            percentage=min(1.0, max(0.0, battery_pct / 100.0)),
            power_supply_status=_DISCHARGING,
            power_supply_health=_HEALTH_UNKNOWN,
            power_supply_technology=_LIPO,
            present=True,
            cell_voltage=np.zeros(0, dtype=np.float32),
            cell_temperature=np.zeros(0, dtype=np.float32),
            location="",
            serial_number="",
        )
        return self._encode(message, BATTERY)

    def encode_target(self, box_px: BoxPx | None, width_px: int, height_px: int) -> bytes:
        """A sensor_msgs/RegionOfInterest of the tracked box (all zero: no target)."""
        x = y = w = h = 0
        if box_px is not None:
            clipped = box_px.clipped(width_px, height_px)
            if clipped is not None:
                x, y = round(clipped.x), round(clipped.y)
                w, h = round(clipped.w), round(clipped.h)
        message = self._t[ROI](x_offset=x, y_offset=y, height=h, width=w, do_rectify=False)
        return self._encode(message, ROI)

    def encode_string(self, text: str) -> bytes:
        return self._encode(self._t[STRING](data=text), STRING)

    def decode_string(self, raw: bytes, limit_bytes: int = MAX_STATE_BYTES) -> str:
        """The text of a std_msgs/String.

        Raises:
            BadMessage: over the limit, or not a String.
        """
        return str(self.decode(raw, STRING, limit_bytes).data)

    def encode_state(self, state: dict[str, Any]) -> bytes:
        """`state` as JSON in a std_msgs/String (the node's `NAME/state`)."""
        return self.encode_string(json.dumps(state, separators=(",", ":")))

    # --- obeyed by the node -------------------------------------------------------

    def decode_twist(self, raw: bytes) -> Command:
        """The `Command` of a cmd_vel Twist (REP-103, each component a fraction of the
        drone's limit): linear.x forward -> pitch, linear.y left -> roll, linear.z up ->
        vz, angular.z counter-clockwise -> yaw_rate. Values beyond [-1, 1] are clipped;
        angular.x and angular.y are ignored (no drone here takes them).

        Raises:
            BadMessage: over MAX_COMMAND_BYTES, not a Twist, or a value not finite.
        """
        message = self.decode(raw, TWIST, MAX_COMMAND_BYTES)
        lin, ang = message.linear, message.angular
        values = (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
        if not all(math.isfinite(v) for v in values):
            raise BadMessage(f"a Twist with a value that is not finite: {values}")
        return Command.clamped(roll=lin.y, pitch=lin.x, vz=lin.z, yaw_rate=ang.z)

    def encode_twist(self, command: Command) -> bytes:
        """The cmd_vel Twist of `command` (the inverse of `decode_twist`)."""
        v3 = self._t["geometry_msgs/msg/Vector3"]
        message = self._t[TWIST](
            linear=v3(x=command.pitch, y=command.roll, z=command.vz),
            angular=v3(x=0.0, y=0.0, z=command.yaw_rate),
        )
        return self._encode(message, TWIST)

    def decode_empty(self, raw: bytes) -> None:
        """Check a std_msgs/Empty (takeoff, land, emergency, reset).

        Raises:
            BadMessage: over MAX_COMMAND_BYTES, or not an Empty.
        """
        self.decode(raw, EMPTY, MAX_COMMAND_BYTES)

    def encode_empty(self) -> bytes:
        return self._encode(self._t[EMPTY](structure_needs_at_least_one_member=0), EMPTY)


def bounded_jpeg(image: npt.NDArray[np.uint8], quality: int) -> bytes | None:
    """JPEG of `image` within MAX_JPEG_BYTES, lowering the quality as needed; None if
    even quality 20 is too big."""
    while True:
        jpeg = encode_jpeg(image, quality)
        if len(jpeg) <= MAX_JPEG_BYTES:
            return jpeg
        if quality <= 20:
            return None
        quality = max(20, quality - 20)


def dead_reckon(pose: OdomPose, previous: Telemetry | None, now: Telemetry) -> OdomPose:
    """The pose moved on by the body velocity over the time between two samples."""
    if previous is None:
        return OdomPose(pose.x_m, pose.y_m, now.altitude_m, now.yaw_rad)
    dt_s = min(max(0.0, now.time_s - previous.time_s), 1.0)
    c, s = math.cos(now.yaw_rad), math.sin(now.yaw_rad)
    return OdomPose(
        pose.x_m + (now.vx_m_s * c - now.vy_m_s * s) * dt_s,
        pose.y_m + (now.vx_m_s * s + now.vy_m_s * c) * dt_s,
        now.altitude_m,
        now.yaw_rad,
    )
