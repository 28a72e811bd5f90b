from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sketchpilot.clock import FakeClock
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.fleet.bus import BusDrops
from sketchpilot.fleet.gallery import gallery_path
from sketchpilot.fleet.node import NodeParams
from sketchpilot.fleet.ros import MAX_JPEG_BYTES, OdomPose, bounded_jpeg, dead_reckon
from sketchpilot.fleet.site import _under_drone


def test_a_frame_too_detailed_for_one_batch_is_sent_at_a_lower_quality() -> None:
    rng = np.random.default_rng(3)
    # Noise: 320 x 240 is 91 kB at quality 95 and fits at 75; 1280 x 720 never fits.
    noise = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    jpeg = bounded_jpeg(noise, 95)
    assert jpeg is not None and 30_000 < len(jpeg) <= MAX_JPEG_BYTES
    assert bounded_jpeg(rng.integers(0, 256, (720, 1280, 3), dtype=np.uint8), 95) is None
    flat = np.full((180, 320, 3), 100, np.uint8)
    small = bounded_jpeg(flat, 80)
    assert small is not None and small[:2] == b"\xff\xd8"


def test_drops_are_counted_by_topic_and_warned_once_a_second(
    caplog: pytest.LogCaptureFixture,
) -> None:
    clock = FakeClock()
    drops = BusDrops(clock)
    for _ in range(3):
        drops.drop("d1/cmd_vel", "junk")
    clock.advance(1.0)
    drops.drop("d1/cmd_vel", "junk")
    drops.drop("d1/land", "junk")
    assert drops.counts == {"d1/cmd_vel": 4, "d1/land": 1} and drops.total == 5
    warnings = [r for r in caplog.records if "dropped a message" in r.getMessage()]
    assert len(warnings) == 3


def test_dead_reckoning_moves_along_the_heading() -> None:
    t0 = Telemetry(0.0, DroneState.FLYING, 90.0, 1.0, yaw_rad=math.pi / 2, vx_m_s=1.0)
    t1 = Telemetry(0.5, DroneState.FLYING, 90.0, 1.2, yaw_rad=math.pi / 2, vx_m_s=1.0)
    pose = dead_reckon(OdomPose(0, 0, 0, 0), None, t0)
    pose = dead_reckon(pose, t0, t1)
    assert pose.x_m == pytest.approx(0.0, abs=1e-9) and pose.y_m == pytest.approx(0.5)
    assert pose.z_m == 1.2


@pytest.mark.parametrize(
    "path, ok",
    [
        ("/api/collections", True),
        ("/api/collections/ball-1?limit=12", True),
        ("/data/ball-1/images/000001.jpg", True),
        ("/data/../secret", False),
        ("/api/state", False),
        ("/api/collectionsx", False),
        ("/healthz", False),
    ],
)
def test_the_gallery_relay_serves_gallery_paths_only(path: str, ok: bool) -> None:
    assert gallery_path(path) is ok


def test_relayed_image_links_point_under_the_drone() -> None:
    body = json.dumps({"samples": [{"image": "/data/c/images/1.jpg"}, {"image": 3}]}).encode()
    moved = json.loads(_under_drone("d1", body))
    assert moved["samples"][0]["image"] == "/d/d1/data/c/images/1.jpg"
    assert _under_drone("d1", b"not json") == b"not json"


def test_node_params_refuse_values_out_of_range() -> None:
    for bad in ({"video_max_fps": 0}, {"jpeg_quality": 10}, {"cmd_vel_timeout_s": math.nan}):
        with pytest.raises(ValueError):
            NodeParams(**bad)  # type: ignore[arg-type]
