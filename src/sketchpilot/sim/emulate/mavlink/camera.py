"""The emulated vehicle's camera: a MAVLink component of its own (compid 100), as the
camera protocol has it (HEARTBEAT of MAV_TYPE_CAMERA, CAMERA_INFORMATION and
VIDEO_STREAM_INFORMATION on request, the latter also pushed at 1 Hz because MAVSDK
asks for it only every 20 s). Pure: messages in, frames out.
"""

from __future__ import annotations

import math
from typing import Any

from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.wire import MAV
from sketchpilot.sim.emulate.mavlink import streams

CAMERA = wire.CAMERA_COMPONENT_ID


class Schedule:
    """When each periodic message is next due."""

    def __init__(self) -> None:
        self._due: dict[str, float] = {}

    def due(self, name: str, period_s: float, now_s: float) -> bool:
        """True (and the next one booked `period_s` later) when `name` is due at `now_s`."""
        due = self._due.get(name, now_s)
        if now_s < due:
            return False
        self._due[name] = max(due + period_s, now_s)
        return True


class CameraComponent:
    """The camera: its answers to commands, and its periodic messages.

    video_port: the UDP port its RTP stream goes to. size_px, fps, hfov_deg: the picture.
    """

    def __init__(
        self,
        codec: wire.MavlinkCodec,
        *,
        video_port: int,
        size_px: tuple[int, int],
        fps: float,
        hfov_deg: float,
    ) -> None:
        self._codec = codec
        self._video_port = video_port
        self._size_px = size_px
        self._fps = fps
        self._hfov_deg = hfov_deg
        self._schedule = Schedule()
        self.unsupported = 0

    def _encode(self, msg: object) -> bytes:
        return self._codec.encode(msg, component_id=CAMERA)

    def _ack(self, msg: Any, result: int) -> bytes:
        return self._encode(
            MAV.MAVLink_command_ack_message(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )

    def video_info(self) -> object:
        width, height = self._size_px
        return streams.video_stream_information(
            self._video_port, width, height, self._fps, self._hfov_deg
        )

    def command(self, msg: Any, param1: float, time_boot_ms: int) -> list[bytes]:
        """Answers to a COMMAND_LONG/COMMAND_INT addressed to the camera."""
        wanted = int(param1) if math.isfinite(param1) else -1
        if msg.command == wire.CMD_REQUEST_MESSAGE and wanted == wire.MSG_CAMERA_INFORMATION:
            width, height = self._size_px
            info = streams.camera_information(width, height, time_boot_ms)
            return [self._ack(msg, wire.MAV_RESULT_ACCEPTED), self._encode(info)]
        if msg.command == wire.CMD_REQUEST_MESSAGE and wanted == wire.MSG_VIDEO_STREAM_INFORMATION:
            return [self._ack(msg, wire.MAV_RESULT_ACCEPTED), self._encode(self.video_info())]
        # Capture settings, storage, zoom...: not this camera's (MAVSDK polls 260/262/270).
        self.unsupported += 1
        return [self._ack(msg, wire.MAV_RESULT_UNSUPPORTED)]

    def poll(self, now_s: float) -> list[bytes]:
        out = []
        if self._schedule.due("heartbeat", 1.0, now_s):
            out.append(self._encode(streams.camera_heartbeat()))
        if self._schedule.due("video", 1.0, now_s):
            out.append(self._encode(self.video_info()))
        return out
