"""`DatasetSample`: one kept image of a collection and everything known about it.

A sample is one line of `samples.jsonl` (see `sketchpilot.dataset.store`) and one
message of a flight log's dataset channel.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass

from sketchpilot.dataset.codec import (
    JsonObject,
    box_from_json,
    box_to_json,
    get_float,
    get_int,
    get_optional_float,
    get_str,
    pose_from_json,
    pose_to_json,
    require_mapping,
    telemetry_from_json,
    telemetry_to_json,
)
from sketchpilot.drone.api import Telemetry
from sketchpilot.geometry import BoxPx, Pose, wrap_angle_rad

SAMPLE_FORMAT_VERSION = 1
IMAGE_NAME_DIGITS = 6
_IMAGE_FILE = re.compile(r"images/(\d{6,})\.jpg")


def image_file_name(index: int) -> str:
    """The image path of sample `index` relative to the collection: images/000001.jpg."""
    if index < 1:
        raise ValueError(f"sample index must be >= 1, got {index}")
    return f"images/{index:0{IMAGE_NAME_DIGITS}d}.jpg"


@dataclass(frozen=True, slots=True)
class DatasetSample:
    """One kept image with its annotation.

    index: 1, 2, 3... in collection order; image_file is `image_file_name(index)`.
    width_px, height_px: the saved image's size. box_px: the target's box in it,
    clipped to the image. psr: the tracker's peak-to-sidelobe ratio for that frame.
    capture_time_s: the frame's capture time (the flight clock). frame_id: the
    camera's frame number. label: the name the user gave the target (non-empty).
    telemetry: the drone's newest telemetry at capture, when known.
    truth_pose: the drone's ground-truth pose (simulator only).
    target_bearing_rad: the target's azimuth seen from the drone, world frame
    (simulator only; `sketchpilot.sim.truth.ObjectTruth.bearing_rad`).

    Raises:
        ValueError: a field is out of range, or the box is not inside the image.
    """

    index: int
    width_px: int
    height_px: int
    box_px: BoxPx
    psr: float
    capture_time_s: float
    frame_id: int
    label: str
    telemetry: Telemetry | None = None
    truth_pose: Pose | None = None
    target_bearing_rad: float | None = None

    def __post_init__(self) -> None:
        image_file_name(self.index)
        if self.width_px < 1 or self.height_px < 1:
            raise ValueError(f"image size must be positive, got {self.width_px}x{self.height_px}")
        if not self.box_px.inside(self.width_px, self.height_px):
            raise ValueError(
                f"box {self.box_px.as_list()} is not inside the "
                f"{self.width_px}x{self.height_px} image"
            )
        for name in ("psr", "capture_time_s"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"DatasetSample.{name} must be finite, got {getattr(self, name)}")
        if self.target_bearing_rad is not None and not math.isfinite(self.target_bearing_rad):
            raise ValueError(f"target_bearing_rad must be finite, got {self.target_bearing_rad}")
        if not self.label.strip():
            raise ValueError("the target's label must not be empty")
        if "\n" in self.label or "\r" in self.label:
            raise ValueError(f"the target's label must be one line, got {self.label!r}")

    @property
    def image_file(self) -> str:
        return image_file_name(self.index)

    @property
    def view_azimuth_rad(self) -> float | None:
        """Where the drone stood around the target, world frame, in [-pi, pi).

        From ground truth when there is some (the opposite of the target's bearing),
        otherwise from the drone's heading (it faces the target while tracking, so it
        stands at heading + pi); None when neither is known.
        """
        if self.target_bearing_rad is not None:
            return wrap_angle_rad(self.target_bearing_rad + math.pi)
        if self.truth_pose is not None:
            return wrap_angle_rad(self.truth_pose.yaw_rad + math.pi)
        if self.telemetry is not None:
            return wrap_angle_rad(self.telemetry.yaw_rad + math.pi)
        return None

    @property
    def view_from_truth(self) -> bool:
        return self.target_bearing_rad is not None or self.truth_pose is not None

    def to_json(self) -> JsonObject:
        return {
            "version": SAMPLE_FORMAT_VERSION,
            "index": self.index,
            "image_file": self.image_file,
            "width_px": self.width_px,
            "height_px": self.height_px,
            "box_px": box_to_json(self.box_px),
            "psr": self.psr,
            "capture_time_s": self.capture_time_s,
            "frame_id": self.frame_id,
            "label": self.label,
            "telemetry": None if self.telemetry is None else telemetry_to_json(self.telemetry),
            "truth_pose": None if self.truth_pose is None else pose_to_json(self.truth_pose),
            "target_bearing_rad": self.target_bearing_rad,
        }

    def to_json_line(self) -> bytes:
        """One line of samples.jsonl, newline included."""
        return (json.dumps(self.to_json(), separators=(",", ":"), allow_nan=False) + "\n").encode()

    @classmethod
    def from_json(cls, value: object) -> DatasetSample:
        """Raises ValueError naming the bad field."""
        what = "sample"
        obj = require_mapping(value, what)
        version = obj.get("version")
        if version != SAMPLE_FORMAT_VERSION:
            raise ValueError(f"unsupported sample format version {version!r}")
        index = get_int(obj, "index", what)
        image_file = get_str(obj, "image_file", what)
        if image_file != image_file_name(index):
            raise ValueError(f"sample {index} names image {image_file!r}, expected the standard")
        telemetry = obj.get("telemetry")
        pose = obj.get("truth_pose")
        return cls(
            index=index,
            width_px=get_int(obj, "width_px", what),
            height_px=get_int(obj, "height_px", what),
            box_px=box_from_json(obj.get("box_px"), f"{what}.box_px"),
            psr=get_float(obj, "psr", what),
            capture_time_s=get_float(obj, "capture_time_s", what),
            frame_id=get_int(obj, "frame_id", what),
            label=get_str(obj, "label", what),
            telemetry=None if telemetry is None else telemetry_from_json(telemetry),
            truth_pose=None if pose is None else pose_from_json(pose, f"{what}.truth_pose"),
            target_bearing_rad=get_optional_float(obj, "target_bearing_rad", what),
        )

    @classmethod
    def from_json_line(cls, line: bytes | str) -> DatasetSample:
        try:
            value = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ValueError(f"not a JSON line: {exc}") from None
        return cls.from_json(value)


def index_of_image_file(name: str) -> int | None:
    """The sample index of "images/000042.jpg", or None for any other name."""
    match = _IMAGE_FILE.fullmatch(name)
    return int(match.group(1)) if match else None
