from __future__ import annotations

import pytest

from sketchpilot.fleet.keys import (
    DroneKeys,
    check_name,
    ground_token,
    name_of_token,
    page_key_parts,
    ros2dds_tokens,
)


def test_topics_are_the_ros_names_without_the_leading_slash() -> None:
    keys = DroneKeys("drone1")
    assert keys.image == "drone1/camera/image_raw/compressed"
    assert keys.camera_info == "drone1/camera/camera_info"
    assert keys.cmd_vel == "drone1/cmd_vel"
    assert (keys.odom, keys.imu, keys.battery) == ("drone1/odom", "drone1/imu", "drone1/battery")
    assert (keys.target, keys.state) == ("drone1/target", "drone1/state")
    assert (keys.takeoff, keys.land, keys.emergency, keys.reset) == (
        "drone1/takeoff",
        "drone1/land",
        "drone1/emergency",
        "drone1/reset",
    )


def test_discovery_keys_sit_under_a_verbatim_chunk() -> None:
    keys = DroneKeys("d2")
    assert keys.token == "sketchpilot/@v1/fleet/d2"
    assert keys.info == "sketchpilot/@v1/fleet/d2/info"
    assert ground_token("abc123") == "sketchpilot/@v1/ground/abc123"


@pytest.mark.parametrize("name", ["", "1drone", "drone-1", "a/b", "a b", "x" * 64, "dr*"])
def test_names_that_are_not_ros_namespace_tokens_are_refused(name: str) -> None:
    with pytest.raises(ValueError, match="drone name"):
        check_name(name)


def test_token_keys_give_back_the_name() -> None:
    assert name_of_token(DroneKeys("drone_7").token) == "drone_7"
    assert name_of_token("sketchpilot/@v1/fleet/a/b") is None
    assert name_of_token("other/fleet/a") is None


def test_page_keys_round_trip_and_junk_is_refused() -> None:
    keys = DroneKeys("d1")
    assert page_key_parts(keys.page_up("c0ffee")) == ("d1", "c0ffee", "up")
    assert page_key_parts(keys.page_down("c0ffee")) == ("d1", "c0ffee", "down")
    assert page_key_parts("sketchpilot/@v1/fleet/d1/page/c/sideways") is None
    assert page_key_parts("sketchpilot/@v1/fleet/d1/info") is None
    with pytest.raises(ValueError):
        keys.page_up("a/b")


def test_bridge_tokens_name_each_topic_and_type_as_the_ros2dds_bridge_does() -> None:
    tokens = ros2dds_tokens("f93dc0e7", DroneKeys("d1"))
    assert "@/f93dc0e7/@ros2_lv/MP/d1§odom/nav_msgs§msg§Odometry/:::" in tokens
    assert "@/f93dc0e7/@ros2_lv/MS/d1§cmd_vel/geometry_msgs§msg§Twist/:::" in tokens
    assert (
        "@/f93dc0e7/@ros2_lv/MP/d1§camera§image_raw§compressed/"
        "sensor_msgs§msg§CompressedImage/:::" in tokens
    )
    assert len(tokens) == 12
