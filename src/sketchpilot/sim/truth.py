"""Ground truth from the simulator, for evaluation only.

These types never pass through the `Drone` interface: a real drone has no ground truth.
The simulator publishes one `GroundTruth` per rendered frame (same frame_id) and the
evaluation code (tests, benchmarks, dataset coverage, study metrics) reads it from the
simulated drone directly.
"""

from __future__ import annotations

from dataclasses import dataclass

from sketchpilot.geometry import BoxPx, Pose


@dataclass(frozen=True, slots=True)
class ObjectTruth:
    """A named object of the world as the camera sees it in one frame.

    box_px: its projected box clipped to the image, or None when not visible.
    visible: in front of the camera, inside the image and not fully hidden.
    position_m: its centre in the world frame. distance_m: from the camera.
    bearing_rad: the object's azimuth seen from the drone, world frame (for coverage:
    the drone's azimuth around the object is bearing_rad + pi).
    """

    name: str
    label: str
    box_px: BoxPx | None
    visible: bool
    position_m: tuple[float, float, float]
    distance_m: float
    bearing_rad: float


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """The simulator's ground truth at one rendered frame."""

    frame_id: int
    time_s: float
    pose: Pose
    objects: tuple[ObjectTruth, ...]

    def object(self, name: str) -> ObjectTruth:
        for obj in self.objects:
            if obj.name == name:
                return obj
        names = ", ".join(o.name for o in self.objects)
        raise KeyError(f"no object named {name!r} in the world (objects: {names})")
