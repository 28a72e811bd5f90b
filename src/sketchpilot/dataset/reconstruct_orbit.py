"""A collection of photos round an object, rendered by the simulator at known poses.

For tests and benchmarks of reconstruction: instead of flying an orbit (a minute of
simulated flight per minute of photos), the drone is placed at `count` evenly spaced
points of a circle round the object, facing it, and the front camera renders each view
in this process. Each sample carries what a flown collection carries: the ground-truth
pose, the target's box and bearing, and telemetry whose body velocities are those of
flying the circle at the given speed (so dead reckoning from them works), and the
collection gets its camera.json.

Import this module only where the simulator may run in-process (it imports MuJoCo; see
`sketchpilot.sim.gl`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.geometry import Pose
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.engine import SimWorld

from .camera import write_camera
from .store import CollectionWriter


@dataclass(frozen=True, slots=True)
class OrbitShot:
    """The circle: target (an object of the world), count photos (>= 1), radius_m from
    the object's centre (0.3-5), height_m of the drone's centre above the floor,
    start_deg (the first photo's azimuth round the object, world frame), span_deg (how
    far round, (0, 3600]: past 360 it goes round again), speed_deg_s (for the
    telemetry's velocities and the photos' times).

    Raises:
        ValueError: a value out of its range.
    """

    target: str = "ball"
    count: int = 24
    radius_m: float = 1.1
    height_m: float = 1.1
    start_deg: float = 0.0
    span_deg: float = 360.0
    speed_deg_s: float = 10.0

    def __post_init__(self) -> None:
        if self.count < 1:
            raise ValueError(f"count must be >= 1, got {self.count}")
        if not 0.3 <= self.radius_m <= 5.0:
            raise ValueError(f"radius_m must be 0.3-5, got {self.radius_m}")
        if not 0.0 < self.span_deg <= 3600.0:
            raise ValueError(f"span_deg must be in (0, 3600], got {self.span_deg}")
        if not 0.0 < self.speed_deg_s <= 90.0:
            raise ValueError(f"speed_deg_s must be in (0, 90], got {self.speed_deg_s}")


def render_orbit(root: Path, name: str, shot: OrbitShot, config: SimConfig | None = None) -> Path:
    """Write collection `root/name` of `shot`; returns its folder.

    Raises:
        ValueError: no such object, or a pose of the circle is outside the room or
            inside furniture.
        CollectionError: the collection cannot be written.
    """
    cfg = config or SimConfig()
    target = cfg.world.object(shot.target)
    cx, cy, _ = target.center_m
    step_deg = (
        shot.span_deg / shot.count
        if shot.span_deg >= 360
        else shot.span_deg / max(1, shot.count - 1)
    )
    dt_s = step_deg / shot.speed_deg_s
    # Flying the circle counter-clockwise while facing its centre: the drone slides to
    # its right (body -y) at radius times the angular rate.
    vy_m_s = -shot.radius_m * math.radians(shot.speed_deg_s)
    world = SimWorld(cfg)
    try:
        with CollectionWriter(root, name) as writer:
            write_camera(writer.directory, cfg.camera_info)
            for i in range(shot.count):
                azimuth = math.radians(shot.start_deg + i * step_deg)
                x = cx + shot.radius_m * math.cos(azimuth)
                y = cy + shot.radius_m * math.sin(azimuth)
                yaw = math.atan2(cy - y, cx - x)
                world.place(Pose(x, y, shot.height_m, yaw))
                frame = world.render()
                obj = frame.truth.object(shot.target)
                if obj.box_px is None:
                    raise ValueError(f"the {shot.target} is not in view from azimuth {azimuth}")
                time_s = i * dt_s
                pose = frame.truth.pose
                writer.add(
                    frame.image,
                    box_px=obj.box_px,
                    psr=50.0,
                    capture_time_s=time_s,
                    frame_id=frame.frame_id,
                    label=obj.label,
                    telemetry=Telemetry(
                        time_s=time_s,
                        state=DroneState.FLYING,
                        battery_pct=90.0,
                        altitude_m=pose.z_m,
                        roll_rad=pose.roll_rad,
                        pitch_rad=pose.pitch_rad,
                        yaw_rad=pose.yaw_rad,
                        vy_m_s=vy_m_s,
                    ),
                    truth_pose=pose,
                    target_bearing_rad=obj.bearing_rad,
                )
            return writer.directory
    finally:
        world.close()
