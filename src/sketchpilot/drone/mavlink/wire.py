"""MAVLink 2 on the wire: the numbers both ends agree on, and a datagram codec.

Pure: no sockets, no clocks. Messages are pymavlink's generated classes (the
ardupilotmega dialect, a superset of common.xml), encoded and decoded by a
`MavlinkCodec` that turns each UDP datagram into the messages it holds and counts
what it could not use instead of raising.

Mode numbers, bit masks and component ids are MAVLink's (common.xml) and the
autopilots' own (PX4 `px4_custom_mode.h`, ArduPilot Copter `mode.h`), under their
vendor names.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

# pymavlink's generated module: message classes, enums, `MAVLink` encoder.
MAV: Any = mavlink

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER: what ground stations use
AUTOPILOT_COMPONENT_ID = 1  # MAV_COMP_ID_AUTOPILOT1
CAMERA_COMPONENT_ID = 100  # MAV_COMP_ID_CAMERA
VEHICLE_SYSTEM_ID = 1

# SET_POSITION_TARGET_LOCAL_NED.type_mask: ignore position, acceleration and yaw; use
# vx, vy, vz and yaw_rate (MAVSDK offboard_impl.cpp, ArduPilot "copter commands in
# guided mode"): 0x05C7.
VELOCITY_YAW_RATE_MASK = 1479
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_OFFSET_NED = 9
# MAV_CMD_COMPONENT_ARM_DISARM param2 that disarms in flight (kill).
KILL_MAGIC = 21196.0

# MAV_LANDED_STATE
LANDED_UNDEFINED = 0
LANDED_ON_GROUND = 1
LANDED_IN_AIR = 2
LANDED_TAKEOFF = 3
LANDED_LANDING = 4

MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4
MAV_RESULT_IN_PROGRESS = 5

RESULT_NAMES = {
    0: "accepted",
    1: "temporarily rejected",
    2: "denied",
    3: "unsupported",
    4: "failed",
    5: "in progress",
    6: "cancelled",
}

MAV_TYPE_QUADROTOR = 2
MAV_TYPE_GCS = 6
MAV_TYPE_CAMERA = 30
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4

# MAV_CMD
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
CMD_SET_MESSAGE_INTERVAL = 511
CMD_REQUEST_MESSAGE = 512
CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520

COMMAND_NAMES = {
    CMD_NAV_LAND: "land",
    CMD_NAV_TAKEOFF: "take-off",
    CMD_DO_SET_MODE: "set mode",
    CMD_COMPONENT_ARM_DISARM: "arm/disarm",
    CMD_SET_MESSAGE_INTERVAL: "set message interval",
    CMD_REQUEST_MESSAGE: "request message",
}

# Message ids used as REQUEST_MESSAGE parameters.
MSG_AUTOPILOT_VERSION = 148
MSG_HOME_POSITION = 242
MSG_CAMERA_INFORMATION = 259
MSG_VIDEO_STREAM_INFORMATION = 269


class Flavour(enum.Enum):
    """Which autopilot a vehicle runs, from its HEARTBEAT.autopilot."""

    PX4 = "px4"
    ARDUPILOT = "ardupilot"

    @classmethod
    def from_autopilot(cls, autopilot: int) -> Flavour | None:
        return {MAV_AUTOPILOT_PX4: cls.PX4, MAV_AUTOPILOT_ARDUPILOTMEGA: cls.ARDUPILOT}.get(
            autopilot
        )

    @property
    def autopilot(self) -> int:
        return MAV_AUTOPILOT_PX4 if self is Flavour.PX4 else MAV_AUTOPILOT_ARDUPILOTMEGA


class Px4Main(enum.IntEnum):
    """PX4 main modes (custom_mode bits 16-23)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class Px4Auto(enum.IntEnum):
    """PX4 AUTO sub-modes (custom_mode bits 24-31)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3  # "Hold"
    MISSION = 4
    RTL = 5
    LAND = 6


class CopterMode(enum.IntEnum):
    """ArduPilot Copter modes (custom_mode is the number itself)."""

    STABILIZE = 0
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9
    POSHOLD = 16
    BRAKE = 17


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode for a PX4 main mode and sub-mode."""
    return (main & 0xFF) << 16 | (sub & 0xFF) << 24


def px4_mode_of(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 HEARTBEAT.custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


PX4_HOLD = px4_custom_mode(Px4Main.AUTO, Px4Auto.LOITER)
PX4_TAKEOFF = px4_custom_mode(Px4Main.AUTO, Px4Auto.TAKEOFF)
PX4_LAND = px4_custom_mode(Px4Main.AUTO, Px4Auto.LAND)
PX4_OFFBOARD = px4_custom_mode(Px4Main.OFFBOARD)


def mode_name(flavour: Flavour, custom_mode: int) -> str:
    """A mode as its autopilot's ground stations name it ("OFFBOARD", "GUIDED", ...)."""
    if flavour is Flavour.ARDUPILOT:
        try:
            return CopterMode(custom_mode).name
        except ValueError:
            return f"mode {custom_mode}"
    main, sub = px4_mode_of(custom_mode)
    if main == Px4Main.AUTO:
        try:
            return f"AUTO.{Px4Auto(sub).name}"
        except ValueError:
            return f"AUTO.{sub}"
    try:
        return Px4Main(main).name
    except ValueError:
        return f"mode {main}.{sub}"


def text_of(field: object) -> str:
    """A MAVLink char[] field as text (pymavlink gives str or bytes, NUL-padded)."""
    if isinstance(field, bytes):
        field = field.decode("utf-8", "replace")
    return str(field).split("\0", 1)[0]


@dataclass(frozen=True, slots=True)
class Decoded:
    """What one datagram held: the messages, and how many frames were unusable."""

    messages: tuple[Any, ...]
    bad_frames: int


class MavlinkCodec:
    """Encodes messages from one (system, component) and decodes datagrams.

    `encode(msg)` returns the MAVLink 2 frame; `decode(datagram)` returns every good
    message in it. A frame with a bad checksum, an unknown id, bad flags or a truncated
    end is skipped and counted in `Decoded.bad_frames` (and `bad_frames` in total); a
    datagram is never allowed to spoil the next one (the parser starts afresh).
    """

    def __init__(self, system_id: int, component_id: int) -> None:
        if not (1 <= system_id <= 255 and 0 <= component_id <= 255):
            raise ValueError(f"bad MAVLink address {system_id}/{component_id}")
        self.system_id = system_id
        self.component_id = component_id
        self._out = MAV.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._in = self._fresh_parser()
        self.bad_frames = 0

    @staticmethod
    def _fresh_parser() -> Any:
        parser = MAV.MAVLink(None)
        parser.robust_parsing = True
        return parser

    def encode(self, msg: Any, *, component_id: int | None = None) -> bytes:
        """The frame for `msg`, from this codec's system (and component, unless given)."""
        out = self._out
        if component_id is not None and component_id != self.component_id:
            out = MAV.MAVLink(None, srcSystem=self.system_id, srcComponent=component_id)
        try:
            return bytes(msg.pack(out))
        except (struct.error, TypeError, ValueError) as exc:
            raise ValueError(f"cannot encode {msg.get_type()}: {exc}") from exc

    def decode(self, datagram: bytes) -> Decoded:
        parser = self._in
        messages: list[Any] = []
        bad = 0
        try:
            found = parser.parse_buffer(datagram) or []
        except (MAV.MAVError, struct.error, ValueError, IndexError, TypeError, KeyError):
            found = []
            bad += 1
        for msg in found:
            if msg.get_type() == "BAD_DATA":
                bad += 1
            else:
                messages.append(msg)
        if parser.buf_len() > 0:
            bad += 1  # a frame cut short: the rest of it will not come in another datagram
        self._in = self._fresh_parser() if parser.buf_len() or bad else parser
        self.bad_frames += bad
        return Decoded(tuple(messages), bad)


def finite_or(value: float, default: float) -> float:
    """`value`, or `default` when it is NaN (MAVLink's "unset" parameter)."""
    return default if not math.isfinite(value) else value
