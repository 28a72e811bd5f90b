"""A node's description, as its `info` queryable answers (JSON) (pure)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from sketchpilot.drone.factory import DRONE_KINDS
from sketchpilot.fleet.keys import check_name

KINDS = DRONE_KINDS
MAX_INFO_BYTES = 4096


@dataclass(frozen=True, slots=True)
class NodeInfo:
    """name: the drone's name (its ROS namespace). kind: one of `--drone`'s kinds.
    camera_*: the front camera (pixels, frames per second, horizontal field of view
    in degrees). version: sketchpilot's version on the node.

    Raises:
        ValueError: a bad name, kind or camera figure.
    """

    name: str
    kind: str
    camera_width_px: int
    camera_height_px: int
    camera_fps: float
    camera_hfov_deg: float
    version: str

    def __post_init__(self) -> None:
        check_name(self.name)
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        for name in ("camera_width_px", "camera_height_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 8192:
                raise ValueError(f"{name} must be an integer 1-8192, got {value!r}")
        for name in ("camera_fps", "camera_hfov_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value!r}")
        if not isinstance(self.version, str) or len(self.version) > 64:
            raise ValueError(f"version must be a short text, got {self.version!r}")

    @property
    def topic_prefix(self) -> str:
        """The ROS namespace of its topics, e.g. "/drone1"."""
        return f"/{self.name}"

    def to_json(self) -> str:
        return json.dumps(
            {
                "name": self.name,
                "kind": self.kind,
                "camera": {
                    "width_px": self.camera_width_px,
                    "height_px": self.camera_height_px,
                    "fps": self.camera_fps,
                    "hfov_deg": self.camera_hfov_deg,
                },
                "topic_prefix": self.topic_prefix,
                "version": self.version,
            }
        )

    @classmethod
    def from_json(cls, text: str | bytes) -> NodeInfo:
        """Parse an info reply.

        Raises:
            ValueError: too long, not JSON, or fields missing or out of range.
        """
        if len(text) > MAX_INFO_BYTES:
            raise ValueError(f"a node description of {len(text)} bytes is too long")
        try:
            data: Any = json.loads(text)
            camera = data["camera"]
            return cls(
                name=data["name"],
                kind=data["kind"],
                camera_width_px=camera["width_px"],
                camera_height_px=camera["height_px"],
                camera_fps=camera["fps"],
                camera_hfov_deg=camera["hfov_deg"],
                version=data["version"],
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"not a node description: missing {exc}") from None
        except json.JSONDecodeError as exc:
            raise ValueError(f"not a node description: {exc}") from None
