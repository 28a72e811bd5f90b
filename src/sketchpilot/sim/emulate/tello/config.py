"""`TelloEmulatorConfig`: where the Tello emulator listens and sends, and its timing."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sketchpilot.drone.tello.commands import CONTROL_UDP_PORT, STATE_UDP_PORT, VIDEO_UDP_PORT


def _port(name: str, value: int, *, allow_zero: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not (0 if allow_zero else 1) <= value <= 65535:
        raise ValueError(f"{name} must be a UDP port number, got {value}")


@dataclass(frozen=True, slots=True)
class TelloEmulatorConfig:
    """Where the emulator listens and sends, and its timing.

    command_port: where it receives commands (0: a free port, see `TelloEmulator.port`).
    state_port, video_port: the client's ports it sends state and video to.
    auto_land_s: it lands after this long without a command (a Tello: 15 s).
    reply_timeout_s: how long ``takeoff``, ``land`` and moves may take before ``error``.
    sdk_version: what ``sdk?`` answers; "13" also sends the SDK 1.3 state string (no
    mission-pad fields).

    Raises:
        ValueError: a port out of range, or a time or rate that is not positive.
    """

    host: str = "127.0.0.1"
    command_port: int = CONTROL_UDP_PORT
    state_port: int = STATE_UDP_PORT
    video_port: int = VIDEO_UDP_PORT
    auto_land_s: float = 15.0
    state_rate_hz: float = 10.0
    control_rate_hz: float = 50.0
    reply_timeout_s: float = 15.0
    video_gop_frames: int = 30
    sdk_version: str = "20"

    def __post_init__(self) -> None:
        _port("command_port", self.command_port, allow_zero=True)
        _port("state_port", self.state_port)
        _port("video_port", self.video_port)
        for name in ("auto_land_s", "state_rate_hz", "control_rate_hz", "reply_timeout_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value}")
        if self.video_gop_frames < 1:
            raise ValueError(f"video_gop_frames must be at least 1, got {self.video_gop_frames}")

    @classmethod
    def from_port_base(cls, port_base: int, **kwargs: Any) -> TelloEmulatorConfig:
        """Ports spaced as the SDK's: commands on N, state to N+1, video to N+2222."""
        _port("port base", port_base)
        if port_base + 2222 > 65535:
            raise ValueError(f"port base {port_base} is too high: video would be above 65535")
        return cls(
            command_port=port_base,
            state_port=port_base + 1,
            video_port=port_base + 2222,
            **kwargs,
        )
