"""The camera a collection was taken with, saved beside it as ``camera.json``.

Structure from motion is faster and more reliable with the camera's intrinsics known
than with them estimated, and the camera's mount offset turns the drone's positions
into the camera's. The collector writes the drone's `CameraInfo` when a collection
starts; older collections, and collections from other tools, have none, and
reconstruction then says so and estimates the focal length itself.

The file (version 1)::

    {"version": 1, "width_px": 640, "height_px": 360, "hfov_deg": 80.0, "fps": 30.0,
     "focal_px": 381.4, "mount_m": [0.26, 0.0, 0.0]}

focal_px is derived (pinhole, principal point at the image centre) and written for
other tools' sake; it is not read back.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from sketchpilot.drone.api import CameraInfo
from sketchpilot.errors import CollectionError

from .codec import get_float, get_int, require_mapping
from .store import write_atomic

CAMERA_FILE = "camera.json"
CAMERA_FORMAT_VERSION = 1


def camera_to_json(camera: CameraInfo) -> bytes:
    """The camera.json bytes of `camera` (one JSON object and a newline)."""
    value = {
        "version": CAMERA_FORMAT_VERSION,
        "width_px": camera.width_px,
        "height_px": camera.height_px,
        "hfov_deg": camera.hfov_deg,
        "fps": camera.fps,
        "focal_px": camera.focal_px,
        "mount_m": list(camera.mount_m),
    }
    return (json.dumps(value, allow_nan=False) + "\n").encode()


def camera_from_json(data: bytes | str) -> CameraInfo:
    """Raises ValueError naming the bad field."""
    try:
        value = json.loads(data)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not JSON: {exc}") from None
    what = "camera"
    obj = require_mapping(value, what)
    if obj.get("version") != CAMERA_FORMAT_VERSION:
        raise ValueError(f"unsupported camera format version {obj.get('version')!r}")
    width, height = get_int(obj, "width_px", what), get_int(obj, "height_px", what)
    hfov, fps = get_float(obj, "hfov_deg", what), get_float(obj, "fps", what)
    if width < 1 or height < 1:
        raise ValueError(f"camera image size must be positive, got {width}x{height}")
    if not 1.0 <= hfov <= 179.0:
        raise ValueError(f"camera hfov_deg must be in [1, 179], got {hfov}")
    mount = obj.get("mount_m", [0.0, 0.0, 0.0])
    if (
        not isinstance(mount, list)
        or len(mount) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in mount)
        or not all(math.isfinite(v) and abs(v) <= 10.0 for v in mount)
    ):
        raise ValueError(f"camera mount_m must be 3 finite numbers within 10 m, got {mount!r}")
    return CameraInfo(width, height, hfov, fps, (float(mount[0]), float(mount[1]), float(mount[2])))


def write_camera(directory: Path, camera: CameraInfo) -> None:
    """Save `camera` as the collection's camera.json (atomically, replacing an old one).

    Raises:
        CollectionError: the write failed.
    """
    write_atomic(Path(directory) / CAMERA_FILE, camera_to_json(camera))


def read_camera(directory: Path) -> CameraInfo | None:
    """The collection's camera, or None when it has no camera.json.

    Raises:
        CollectionError: camera.json cannot be read or is not a camera.
    """
    path = Path(directory) / CAMERA_FILE
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise CollectionError(f"cannot read {path}: {exc.strerror}") from None
    try:
        return camera_from_json(data)
    except ValueError as exc:
        raise CollectionError(f"{path} is not a valid camera file: {exc}") from None
