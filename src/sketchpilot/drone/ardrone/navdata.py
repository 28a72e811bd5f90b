"""Navdata (UDP 5554): parsing and encoding. Pure.

A datagram is a 16-byte header (magic 0x55667788, the 32 drone-state bits, a sequence
number, a vision flag) and then options, each `{u16 id, u16 size, payload}` where the
size counts the 4-byte option header. The last option is the checksum (id 0xFFFF,
size 8): the unsigned 32-bit sum of every byte before it. Everything is little-endian
and packed (SDK navdata_common.h).

The options' layouts and the option record are in `navdata_options`; this module
holds the header, the state bits, the demo option, the checksum and the packet.

Units are converted here and only here: the demo option's millidegrees become radians,
millimetres metres, mm/s m/s. The axes stay the drone's own (x forward, y right, z
down; theta nose-up, phi right-wing-down, psi clockwise); `signs.py` maps them to
sketchpilot's body frame.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

from sketchpilot.drone.ardrone.navdata_options import (
    CHECKSUM_TAG,
    OPTION_HEADER_SIZE,
    FieldValue,
    NavdataError,
    NavdataOption,
    OptionFields,
    option_name,
    payload_struct,
    split_time_s,
)

__all__ = [
    "CHECKSUM_TAG",
    "OPTION_HEADER_SIZE",
    "ArdroneState",
    "CtrlState",
    "Demo",
    "FieldValue",
    "Navdata",
    "NavdataError",
    "NavdataOption",
    "OptionFields",
    "checksum",
    "encode_navdata",
    "option_name",
    "parse_navdata",
    "split_time_s",
]

NAVDATA_HEADER = 0x55667788
# node-ar-drone also accepts this variant of the magic, seen on some firmware.
NAVDATA_HEADER_ALT = 0x55667789
NAVDATA_MAX_SIZE = 4096
HEADER_SIZE = 16
CHECKSUM_OPTION_SIZE = 8
DEMO_TAG = 0
DEMO_SIZE = 148

_HEADER = struct.Struct("<IIII")
_OPTION_HEADER = struct.Struct("<HH")


class ArdroneState(enum.IntFlag):
    """The 32 drone-state bits of the header (SDK config.h def_ardrone_state_mask_t)."""

    FLY = 1 << 0
    VIDEO = 1 << 1
    VISION = 1 << 2
    CONTROL = 1 << 3
    ALTITUDE = 1 << 4
    USER_FEEDBACK_START = 1 << 5
    COMMAND = 1 << 6  # control command ACK (the CONFIG handshake)
    CAMERA = 1 << 7
    TRAVELLING = 1 << 8
    USB = 1 << 9
    NAVDATA_DEMO = 1 << 10
    NAVDATA_BOOTSTRAP = 1 << 11
    MOTORS = 1 << 12
    COM_LOST = 1 << 13
    SOFTWARE_FAULT = 1 << 14
    VBAT_LOW = 1 << 15
    USER_EL = 1 << 16
    TIMER_ELAPSED = 1 << 17
    MAGNETO_NEEDS_CALIB = 1 << 18
    ANGLES_OUT_OF_RANGE = 1 << 19
    WIND = 1 << 20
    ULTRASOUND = 1 << 21
    CUTOUT = 1 << 22
    PIC_VERSION = 1 << 23
    ATCODEC_THREAD_ON = 1 << 24
    NAVDATA_THREAD_ON = 1 << 25
    VIDEO_THREAD_ON = 1 << 26
    ACQ_THREAD_ON = 1 << 27
    CTRL_WATCHDOG = 1 << 28
    ADC_WATCHDOG = 1 << 29
    COM_WATCHDOG = 1 << 30
    EMERGENCY = 1 << 31


class CtrlState(enum.IntEnum):
    """Major control state: the high 16 bits of the demo option's ctrl_state."""

    DEFAULT = 0
    INIT = 1
    LANDED = 2
    FLYING = 3
    HOVERING = 4
    TEST = 5
    TRANS_TAKEOFF = 6
    TRANS_GOTOFIX = 7
    TRANS_LANDING = 8
    TRANS_LOOPING = 9


def _mdeg_to_rad(value_mdeg: float) -> float:
    return math.radians(value_mdeg / 1000.0)


def _finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"Demo.{name} must be finite, got {value!r}")


_DEMO = payload_struct(DEMO_TAG)


@dataclass(frozen=True, slots=True)
class Demo:
    """The demo option (id 0) in SI units, in the drone's own axes (see module docstring).

    ctrl_state: major state (`CtrlState` value, or another int from newer firmware);
    ctrl_minor: the minor state (its meaning depends on the major state).
    battery_pct: 0-100 (the SDK comment says mV; it is a percentage).
    theta/phi/psi_rad: pitch (nose up +), roll (right wing down +), yaw (clockwise +).
    altitude_m: height above the ground (the wire value is millimetres).
    vx/vy/vz_m_s: estimated velocity, drone axes (wire: mm/s).
    detection_camera_type: the tag type searched (3 = none).
    The deprecated matrices and vectors after these fields are not kept.
    """

    ctrl_state: int
    ctrl_minor: int
    battery_pct: int
    theta_rad: float
    phi_rad: float
    psi_rad: float
    altitude_m: float
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float
    num_frames: int = 0
    detection_camera_type: int = 3

    def __post_init__(self) -> None:
        for name in ("theta_rad", "phi_rad", "psi_rad", "altitude_m", "vx_m_s", "vy_m_s"):
            _finite(name, getattr(self, name))
        _finite("vz_m_s", self.vz_m_s)
        if not 0 <= self.ctrl_state <= 0xFFFF or not 0 <= self.ctrl_minor <= 0xFFFF:
            raise ValueError("Demo.ctrl_state and ctrl_minor must each fit 16 bits")
        if not 0 <= self.num_frames <= 0xFFFFFFFF:
            raise ValueError("Demo.num_frames must fit 32 bits")
        if not 0 <= self.detection_camera_type <= 0xFFFFFFFF:
            raise ValueError("Demo.detection_camera_type must fit 32 bits")
        if not 0 <= self.battery_pct <= 0xFFFFFFFF:
            raise ValueError(f"Demo.battery_pct must be >= 0, got {self.battery_pct}")

    @property
    def major(self) -> CtrlState | None:
        """The major state as a `CtrlState`, or None for a value the SDK does not list."""
        try:
            return CtrlState(self.ctrl_state)
        except ValueError:
            return None

    @classmethod
    def from_payload(cls, payload: bytes) -> Demo:
        if len(payload) < _DEMO.size:
            raise NavdataError(f"demo option has {len(payload)} payload bytes, needs {_DEMO.size}")
        values = _DEMO.unpack_from(payload)
        ctrl, battery, theta, phi, psi, altitude_mm, vx, vy, vz, num_frames = values[:10]
        camera_type = values[10 + 9 + 3 + 1]
        try:
            return cls(
                ctrl_state=ctrl >> 16,
                ctrl_minor=ctrl & 0xFFFF,
                battery_pct=battery,
                theta_rad=_mdeg_to_rad(theta),
                phi_rad=_mdeg_to_rad(phi),
                psi_rad=_mdeg_to_rad(psi),
                altitude_m=altitude_mm / 1000.0,
                vx_m_s=vx / 1000.0,
                vy_m_s=vy / 1000.0,
                vz_m_s=vz / 1000.0,
                num_frames=num_frames,
                detection_camera_type=camera_type,
            )
        except ValueError as exc:
            raise NavdataError(f"demo option: {exc}") from None

    def to_payload(self) -> bytes:
        """The 144 payload bytes of this option (deprecated fields zero)."""
        altitude_mm = round(self.altitude_m * 1000.0)
        if not -(2**31) <= altitude_mm < 2**31:
            raise ValueError(f"altitude {self.altitude_m} m does not fit the demo option")
        return _DEMO.pack(
            (self.ctrl_state << 16) | self.ctrl_minor,
            self.battery_pct,
            math.degrees(self.theta_rad) * 1000.0,
            math.degrees(self.phi_rad) * 1000.0,
            math.degrees(self.psi_rad) * 1000.0,
            altitude_mm,
            self.vx_m_s * 1000.0,
            self.vy_m_s * 1000.0,
            self.vz_m_s * 1000.0,
            self.num_frames,
            *([0.0] * 12),
            0,
            self.detection_camera_type,
            *([0.0] * 12),
        )


@dataclass(frozen=True, slots=True)
class Navdata:
    """One navdata datagram, checked and decoded.

    state: the header's 32 state bits. sequence: the drone's packet counter.
    options: every option but the checksum, in wire order, unknown ids included (their
    bytes are kept, never interpreted). demo: the decoded demo option, if present.
    checksum: the checksum the drone sent (verified equal to the byte sum).
    """

    state: ArdroneState
    sequence: int
    vision_defined: bool
    options: tuple[NavdataOption, ...]
    checksum: int
    demo: Demo | None = None

    def option(self, tag: int) -> NavdataOption | None:
        for opt in self.options:
            if opt.tag == tag:
                return opt
        return None

    @property
    def bootstrap(self) -> bool:
        return ArdroneState.NAVDATA_BOOTSTRAP in self.state


def checksum(data: bytes) -> int:
    """The navdata checksum: the unsigned 32-bit sum of the bytes."""
    return sum(data) & 0xFFFFFFFF


def parse_navdata(data: bytes) -> Navdata:
    """Parse and check one navdata datagram.

    Raises:
        NavdataError: wrong magic, too short or too long, an option size below 4 or
        running past the end, no checksum option, or a checksum mismatch.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"navdata must be bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) < HEADER_SIZE + CHECKSUM_OPTION_SIZE:
        raise NavdataError(f"navdata datagram of {len(data)} bytes is too short for a header")
    if len(data) > NAVDATA_MAX_SIZE:
        raise NavdataError(f"navdata datagram of {len(data)} bytes exceeds {NAVDATA_MAX_SIZE}")
    magic, state, sequence, vision = _HEADER.unpack_from(data)
    if magic not in (NAVDATA_HEADER, NAVDATA_HEADER_ALT):
        raise NavdataError(f"bad navdata header magic 0x{magic:08x}")
    options: list[NavdataOption] = []
    pos = HEADER_SIZE
    while True:
        if pos + OPTION_HEADER_SIZE > len(data):
            raise NavdataError(
                f"navdata option header at byte {pos} reads beyond the end ({len(data)} bytes)"
            )
        tag, size = _OPTION_HEADER.unpack_from(data, pos)
        if size < OPTION_HEADER_SIZE:
            raise NavdataError(f"navdata option {tag} at byte {pos} has size {size} < 4")
        if pos + size > len(data):
            raise NavdataError(
                f"navdata option {tag} at byte {pos} (size {size}) reads beyond the end "
                f"({len(data)} bytes)"
            )
        if tag == CHECKSUM_TAG:
            if size != CHECKSUM_OPTION_SIZE:
                raise NavdataError(f"navdata checksum option has size {size}, expected 8")
            (stored,) = struct.unpack_from("<I", data, pos + OPTION_HEADER_SIZE)
            computed = checksum(data[:pos])
            if stored != computed:
                raise NavdataError(
                    f"navdata checksum mismatch: packet says {stored}, bytes sum to {computed}"
                )
            break
        options.append(NavdataOption(tag, data[pos + OPTION_HEADER_SIZE : pos + size]))
        pos += size
    demo_option = next((o for o in options if o.tag == DEMO_TAG), None)
    demo = Demo.from_payload(demo_option.payload) if demo_option is not None else None
    return Navdata(
        state=ArdroneState(state),
        sequence=sequence,
        vision_defined=bool(vision),
        options=tuple(options),
        checksum=computed,
        demo=demo,
    )


def encode_navdata(
    state: ArdroneState,
    sequence: int,
    *,
    demo: Demo | None = None,
    options: Sequence[NavdataOption] = (),
    vision_defined: bool = False,
) -> bytes:
    """Build a datagram: header, the demo option (if given), `options`, checksum.

    Raises ValueError for a sequence number outside 32 bits or an oversized packet.
    """
    if not 0 <= sequence <= 0xFFFFFFFF:
        raise ValueError(f"navdata sequence number must fit 32 bits, got {sequence}")
    parts = [_HEADER.pack(NAVDATA_HEADER, int(state), sequence, int(vision_defined))]
    all_options = list(options)
    if demo is not None:
        all_options.insert(0, NavdataOption(DEMO_TAG, demo.to_payload()))
    for opt in all_options:
        if not 0 <= opt.tag < CHECKSUM_TAG or opt.size > 0xFFFF:
            raise ValueError(f"navdata option {opt.tag} of size {opt.size} cannot be encoded")
        parts.append(_OPTION_HEADER.pack(opt.tag, opt.size) + opt.payload)
    body = b"".join(parts)
    packet = body + _OPTION_HEADER.pack(CHECKSUM_TAG, CHECKSUM_OPTION_SIZE)
    packet += struct.pack("<I", checksum(body))
    if len(packet) > NAVDATA_MAX_SIZE:
        raise ValueError(f"navdata packet of {len(packet)} bytes exceeds {NAVDATA_MAX_SIZE}")
    return packet
