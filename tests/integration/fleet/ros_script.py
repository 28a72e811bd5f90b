"""A third-party program on the fleet's bus: eclipse-zenoh and rosbags only.

It does what a ROS 2 user's node would do through zenoh-bridge-ros2dds: subscribes
to /NAME/camera/image_raw/compressed and /NAME/odom, decodes them, takes off, flies
forward with cmd_vel and lands. It prints one JSON line of what it saw.

usage: python ros_script.py ENDPOINT NAME
"""

import json
import math
import sys
import threading
import time

import zenoh
from rosbags.typesys import Stores, get_typestore

endpoint, name = sys.argv[1], sys.argv[2]
ts = get_typestore(Stores.ROS2_HUMBLE)
Twist, Vector3, Empty = (
    ts.types["geometry_msgs/msg/Twist"],
    ts.types["geometry_msgs/msg/Vector3"],
    ts.types["std_msgs/msg/Empty"],
)
config = zenoh.Config()
config.insert_json5("mode", '"client"')
config.insert_json5("connect/endpoints", json.dumps([endpoint]))
config.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(config)

lock = threading.Lock()
seen = {"images": 0, "jpeg": False, "odom": None}


def on_image(sample):
    msg = ts.deserialize_cdr(sample.payload.to_bytes(), "sensor_msgs/msg/CompressedImage")
    with lock:
        seen["images"] += 1
        seen["jpeg"] = msg.format == "jpeg" and bytes(msg.data[:2]) == b"\xff\xd8"
        seen["size"] = len(msg.data)


def on_odom(sample):
    msg = ts.deserialize_cdr(sample.payload.to_bytes(), "nav_msgs/msg/Odometry")
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
    with lock:
        seen["odom"] = (p.x, p.y, p.z, yaw)


subs = [
    session.declare_subscriber(f"{name}/camera/image_raw/compressed", on_image),
    session.declare_subscriber(f"{name}/odom", on_odom),
]


def odom():
    with lock:
        return seen["odom"]


def wait(check, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


empty = bytes(ts.serialize_cdr(Empty(structure_needs_at_least_one_member=0), "std_msgs/msg/Empty"))
result = {"images_ok": wait(lambda: seen["images"] >= 3 and odom() is not None, 30)}
session.put(f"{name}/takeoff", empty)
result["airborne"] = wait(lambda: odom()[2] > 0.6, 30)
start = odom()
forward = Twist(linear=Vector3(x=0.5, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.0))
raw = bytes(ts.serialize_cdr(forward, "geometry_msgs/msg/Twist"))
for _ in range(20):  # 2 s of cmd_vel at 10 Hz, as a ROS teleop node sends it
    session.put(f"{name}/cmd_vel", raw)
    time.sleep(0.1)
moved = odom()
x0, y0, _, yaw0 = start
result["forward_m"] = (moved[0] - x0) * math.cos(yaw0) + (moved[1] - y0) * math.sin(yaw0)
session.put(f"{name}/land", empty)
result["landed"] = wait(lambda: odom()[2] < 0.25, 30)
with lock:
    result["images"], result["jpeg"], result["jpeg_bytes"] = (
        seen["images"],
        seen["jpeg"],
        seen.get("size"),
    )
print(json.dumps(result), flush=True)
session.close()
