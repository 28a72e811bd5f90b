from __future__ import annotations

import contextlib
import json
import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore

from sketchpilot.command import Command
from sketchpilot.drone.api import CameraInfo, DroneState, Telemetry
from sketchpilot.fleet.ros import (
    MAX_COMMAND_BYTES,
    BadMessage,
    OdomPose,
    RosCodec,
    quaternion,
    yaw_of,
)
from sketchpilot.geometry import BoxPx

CODEC = RosCodec()
# A reader independent of our codec: rosbags' store, as a ROS 2 tool would decode.
STORE = get_typestore(Stores.ROS2_HUMBLE)
TELEMETRY = Telemetry(
    1.0, DroneState.FLYING, 80.0, 1.2, roll_rad=0.1, pitch_rad=-0.05, yaw_rad=0.7, vx_m_s=0.4
)


def _twist(*values: float) -> bytes:
    # CDR by hand: header 00 01 00 00, then six little-endian float64.
    return b"\x00\x01\x00\x00" + struct.pack("<6d", *values)


def test_a_twist_maps_rep103_axes_onto_the_command() -> None:
    command = CODEC.decode_twist(_twist(0.5, 0.25, -0.1, 0.0, 0.0, 0.3))
    assert command == Command(roll=0.25, pitch=0.5, vz=-0.1, yaw_rate=0.3)


def test_twist_components_beyond_one_are_clipped() -> None:
    assert CODEC.decode_twist(_twist(3.0, -2.0, 0, 0, 0, 0)) == Command(roll=-1.0, pitch=1.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_twist_with_a_value_that_is_not_finite_is_refused(bad: float) -> None:
    with pytest.raises(BadMessage, match="not finite"):
        CODEC.decode_twist(_twist(0.1, 0, 0, 0, bad, 0))


def test_short_and_huge_payloads_are_refused() -> None:
    with pytest.raises(BadMessage, match="not a valid"):
        CODEC.decode_twist(b"\x00\x01\x00\x00\x01\x02")
    with pytest.raises(BadMessage, match="over"):
        CODEC.decode_twist(_twist(0, 0, 0, 0, 0, 0) + bytes(MAX_COMMAND_BYTES))
    with pytest.raises(BadMessage):
        CODEC.decode_empty(b"")


@given(st.binary(max_size=300))
def test_no_byte_string_breaks_the_decoders(raw: bytes) -> None:
    for decode in (CODEC.decode_twist, CODEC.decode_empty, CODEC.decode_string):
        with contextlib.suppress(BadMessage):
            decode(raw)


def test_twist_encoding_is_what_rosbags_writes_and_round_trips() -> None:
    command = Command(roll=0.1, pitch=-0.2, vz=0.3, yaw_rate=-0.4)
    raw = CODEC.encode_twist(command)
    assert raw[:4] == b"\x00\x01\x00\x00" and len(raw) == 52
    message = STORE.deserialize_cdr(raw, "geometry_msgs/msg/Twist")
    assert (message.linear.x, message.linear.y, message.angular.z) == (-0.2, 0.1, -0.4)
    assert CODEC.decode_twist(raw) == command


def test_empty_is_the_five_bytes_ros_sends() -> None:
    assert CODEC.encode_empty() == b"\x00\x01\x00\x00\x00"
    CODEC.decode_empty(CODEC.encode_empty())


def test_compressed_image_carries_the_jpeg_and_stamp() -> None:
    jpeg = b"\xff\xd8" + bytes(range(200)) + b"\xff\xd9"
    raw = CODEC.encode_image(jpeg, stamp_ns=1_700_000_000_123_456_789)
    message = STORE.deserialize_cdr(raw, "sensor_msgs/msg/CompressedImage")
    assert message.format == "jpeg" and bytes(message.data) == jpeg
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == (1_700_000_000, 123_456_789)
    assert CODEC.decode_image(raw) == (1_700_000_000_123_456_789, jpeg)


def test_camera_info_is_the_pinhole_of_the_camera() -> None:
    camera = CameraInfo(640, 360, 80.0, 30.0)
    message = STORE.deserialize_cdr(
        CODEC.encode_camera_info(camera, 0), "sensor_msgs/msg/CameraInfo"
    )
    assert (message.width, message.height) == (640, 360)
    assert message.k[0] == pytest.approx(camera.focal_px) and message.k[2] == 320


def test_odometry_round_trips_pose_and_velocity() -> None:
    pose = OdomPose(1.0, -2.0, 1.5, 0.7)
    raw = CODEC.encode_odometry(pose, TELEMETRY, 5)
    message = STORE.deserialize_cdr(raw, "nav_msgs/msg/Odometry")
    assert message.header.frame_id == "odom" and message.child_frame_id == "base_link"
    decoded, velocity = CODEC.decode_odometry(raw)
    assert decoded.x_m == 1.0 and decoded.y_m == -2.0 and decoded.z_m == 1.5
    assert decoded.yaw_rad == pytest.approx(0.7) and velocity == (0.4, 0.0, 0.0)


def test_imu_battery_target_and_state_decode_with_rosbags() -> None:
    imu = STORE.deserialize_cdr(CODEC.encode_imu(TELEMETRY, 0), "sensor_msgs/msg/Imu")
    q = imu.orientation
    assert yaw_of(q.x, q.y, q.z, q.w) == pytest.approx(0.7)
    assert imu.angular_velocity_covariance[0] == -1.0
    battery = STORE.deserialize_cdr(CODEC.encode_battery(80.0, 0), "sensor_msgs/msg/BatteryState")
    assert battery.percentage == pytest.approx(0.8) and battery.present
    roi = STORE.deserialize_cdr(
        CODEC.encode_target(BoxPx(10.4, 20.6, 30, 40), 640, 360), "sensor_msgs/msg/RegionOfInterest"
    )
    assert (roi.x_offset, roi.y_offset, roi.width, roi.height) == (10, 21, 30, 40)
    none = STORE.deserialize_cdr(
        CODEC.encode_target(None, 640, 360), "sensor_msgs/msg/RegionOfInterest"
    )
    assert none.width == 0
    text = STORE.deserialize_cdr(CODEC.encode_state({"mode": "MANUAL"}), "std_msgs/msg/String")
    assert json.loads(text.data) == {"mode": "MANUAL"}


@given(st.floats(-3.0, 3.0), st.floats(-1.4, 1.4), st.floats(-math.pi + 0.01, math.pi - 0.01))
def test_quaternions_are_unit_and_keep_the_yaw(roll: float, pitch: float, yaw: float) -> None:
    q = np.array(quaternion(roll, pitch, yaw))
    assert float(np.linalg.norm(q)) == pytest.approx(1.0)
    assert yaw_of(*quaternion(0.0, 0.0, yaw)) == pytest.approx(yaw, abs=1e-9)
