"""Navdata (UDP 5554): parsing and encoding. Pure.

A datagram is a 16-byte header (magic 0x55667788, the 32 drone-state bits, a sequence
number, a vision flag) and then options, each `{u16 id, u16 size, payload}` where the
size counts the 4-byte option header. The last option is the checksum (id 0xFFFF,
size 8): the unsigned 32-bit sum of every byte before it. Everything is little-endian
and packed (SDK navdata_common.h).

Units are converted here and only here: the demo option's millidegrees become radians,
millimetres metres, mm/s m/s. The axes stay the drone's own (x forward, y right, z
down; theta nose-up, phi right-wing-down, psi clockwise); `signs.py` maps them to
sketchpilot's body frame.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from sketchpilot.errors import MalformedPacket

NAVDATA_HEADER = 0x55667788
# node-ar-drone also accepts this variant of the magic, seen on some firmware.
NAVDATA_HEADER_ALT = 0x55667789
NAVDATA_MAX_SIZE = 4096
HEADER_SIZE = 16
OPTION_HEADER_SIZE = 4
CHECKSUM_TAG = 0xFFFF
CHECKSUM_OPTION_SIZE = 8
DEMO_TAG = 0
DEMO_SIZE = 148

_HEADER = struct.Struct("<IIII")
_OPTION_HEADER = struct.Struct("<HH")


class NavdataError(MalformedPacket):
    """A navdata datagram that does not follow the protocol (bad magic, size, checksum)."""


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


# Option names by id, and their field layouts (SDK navdata_common.h, checked against
# the sizes of a real capture). Each field is "name:count+struct code"; a count above 1
# decodes to a tuple. Options may grow at the end in later firmware, so a payload longer
# than its layout is accepted and the extra bytes ignored.
_LAYOUTS: dict[int, tuple[str, str]] = {
    0: (
        "demo",
        "ctrl_state:I vbat_flying_percentage:I theta:f phi:f psi:f altitude:i vx:f vy:f vz:f "
        "num_frames:I detection_camera_rot:9f detection_camera_trans:3f "
        "detection_tag_index:I detection_camera_type:I drone_camera_rot:9f "
        "drone_camera_trans:3f",
    ),
    1: ("time", "time:I"),
    2: (
        "raw_measures",
        "raw_accs:3H raw_gyros:3h raw_gyros_110:2h vbat_raw:I us_debut_echo:H us_fin_echo:H "
        "us_association_echo:H us_distance_echo:H us_courbe_temps:H us_courbe_valeur:H "
        "us_courbe_ref:H flag_echo_ini:H nb_echo:H sum_echo:I alt_temp_raw:i gradient:h",
    ),
    3: (
        "phys_measures",
        "accs_temp:f gyro_temp:H phys_accs:3f phys_gyros:3f alim3v3:I vref_epson:I vref_idg:I",
    ),
    4: ("gyros_offsets", "offset_g:3f"),
    5: ("euler_angles", "theta_a:f phi_a:f"),
    6: (
        "references",
        "ref_theta:i ref_phi:i ref_theta_i:i ref_phi_i:i ref_pitch:i ref_roll:i ref_yaw:i "
        "ref_psi:i vx_ref:f vy_ref:f theta_mod:f phi_mod:f k_v_x:f k_v_y:f k_mode:I "
        "ui_time:f ui_theta:f ui_phi:f ui_psi:f ui_psi_accuracy:f ui_seq:i",
    ),
    7: ("trims", "angular_rates_trim_r:f euler_angles_trim_theta:f euler_angles_trim_phi:f"),
    8: ("rc_references", "rc_ref_pitch:i rc_ref_roll:i rc_ref_yaw:i rc_ref_gaz:i rc_ref_ag:i"),
    9: (
        "pwm",
        "motor:4B sat_motor:4B gaz_feed_forward:f gaz_altitude:f altitude_integral:f vz_ref:f "
        "u_pitch:i u_roll:i u_yaw:i yaw_u_i:f u_pitch_planif:i u_roll_planif:i "
        "u_yaw_planif:i u_gaz_planif:f current_motor:4H altitude_prop:f altitude_der:f",
    ),
    10: (
        "altitude",
        "altitude_vision:i altitude_vz:f altitude_ref:i altitude_raw:i obs_acc_z:f obs_alt:f "
        "obs_x:3f obs_state:I est_vb:2f est_state:I",
    ),
    11: ("vision_raw", "vision_tx_raw:f vision_ty_raw:f vision_tz_raw:f"),
    12: ("vision_of", "of_dx:5f of_dy:5f"),
    13: (
        "vision",
        "vision_state:I vision_misc:i vision_phi_trim:f vision_phi_ref_prop:f "
        "vision_theta_trim:f vision_theta_ref_prop:f new_raw_picture:i theta_capture:f "
        "phi_capture:f psi_capture:f altitude_capture:i time_capture:I body_v:3f "
        "delta_phi:f delta_theta:f delta_psi:f gold_defined:I gold_reset:I gold_x:f gold_y:f",
    ),
    14: (
        "vision_perf",
        "time_szo:f time_corners:f time_compute:f time_tracking:f time_trans:f time_update:f "
        "time_custom:20f",
    ),
    15: ("trackers_send", "locked:30i point:60i"),
    16: (
        "vision_detect",
        "nb_detected:I type:4I xc:4I yc:4I width:4I height:4I dist:4I orientation_angle:4f "
        "rotation:36f translation:12f camera_source:4I",
    ),
    17: ("watchdog", "watchdog:I"),
    18: ("adc_data_frame", "version:I data_frame:32B"),
    19: (
        "video_stream",
        "quant:B frame_size:I frame_number:I atcmd_ref_seq:I atcmd_mean_ref_gap:I "
        "atcmd_var_ref_gap:f atcmd_ref_quality:I out_bitrate:I desired_bitrate:I data:5i "
        "tcp_queue_level:I fifo_queue_level:I",
    ),
    20: ("games", "double_tap_counter:I finish_line_counter:I"),
    21: ("pressure_raw", "up:i ut:h temperature:i pressure:i"),
    22: (
        "magneto",
        "mx:h my:h mz:h magneto_raw:3f magneto_rectified:3f magneto_offset:3f "
        "heading_unwrapped:f heading_gyro_unwrapped:f heading_fusion_unwrapped:f "
        "magneto_calibration_ok:B magneto_state:I magneto_radius:f error_mean:f error_var:f",
    ),
    23: (
        "wind_speed",
        "wind_speed:f wind_angle:f wind_compensation_theta:f wind_compensation_phi:f "
        "state_x:6f magneto_debug:3f",
    ),
    24: (
        # The SDK's bool_t is 32 bits wide: the three flags and the pair at the end are u32.
        "kalman_pressure",
        "offset_pressure:f est_z:f est_zdot:f est_bias_pwm:f est_biais_pression:f "
        "offset_us:f prediction_us:f cov_alt:f cov_pwm:f cov_vitesse:f effet_sol:I "
        "somme_inno:f rejet_us:I u_multisinus:f gaz_altitude:f flag_multisinus:I "
        "flag_multisinus_debut:I",
    ),
    25: (
        "hdvideo_stream",
        "hdvideo_state:I storage_fifo_nb_packets:I storage_fifo_size:I usbkey_size:I "
        "usbkey_freespace:I frame_number:I usbkey_remaining_time:I",
    ),
    # S1 declares link_quality as u32; node-ar-drone reads a float. Expose the raw u32.
    26: ("wifi", "link_quality:I"),
}

# Option 27 is zimmu_3000 (12 bytes) in the public SDK and a 216-byte GPS block on
# firmware 2.4+ with the GPS fitted: the size decides which.
_ZIMMU_LAYOUT = ("zimmu_3000", "vzimmu_lsb:i vzfind:f")
_GPS_LAYOUT = (
    "gps",
    "latitude:d longitude:d elevation:d hdop:d data_available:i zero_validated:i "
    "wpt_validated:i lat0:d lon0:d lat_fuse:d lon_fuse:d gps_state:I x_traj:f x_ref:f "
    "y_traj:f y_ref:f theta_p:f phi_p:f theta_i:f phi_i:f theta_d:f phi_d:f vdop:d pdop:d "
    "speed:f last_frame_timestamp:I degree:f degree_mag:f ehpe:f ehve:f c_n0:f "
    "nb_satellites:I channels:24B gps_plugged:i ephemeris_status:I vx_traj:f vy_traj:f "
    "firmware_status:I",
)

FieldValue = int | float | tuple[int | float, ...]


@dataclass(frozen=True, slots=True)
class _Layout:
    name: str
    struct: struct.Struct
    fields: tuple[tuple[str, int], ...]  # (name, count)


def _compile(name: str, spec: str) -> _Layout:
    fmt = "<"
    fields: list[tuple[str, int]] = []
    for item in spec.split():
        field, code = item.split(":")
        count = int(code[:-1]) if len(code) > 1 else 1
        fmt += code
        fields.append((field, count))
    return _Layout(name, struct.Struct(fmt), tuple(fields))


_COMPILED = {tag: _compile(*layout) for tag, layout in _LAYOUTS.items()}
_ZIMMU = _compile(*_ZIMMU_LAYOUT)
_GPS = _compile(*_GPS_LAYOUT)


def _layout_for(tag: int, payload_size: int) -> _Layout | None:
    if tag == 27:
        return _GPS if payload_size >= _GPS.struct.size else _ZIMMU
    return _COMPILED.get(tag)


def option_name(tag: int) -> str:
    """The SDK name of an option id, or "unknown_<id>"."""
    if tag == CHECKSUM_TAG:
        return "checksum"
    if tag == 27:
        return "zimmu_3000/gps"
    layout = _COMPILED.get(tag)
    return layout.name if layout else f"unknown_{tag}"


def split_time_s(raw: int) -> float:
    """The drone's packed time (top 11 bits seconds, low 21 bits microseconds) in seconds."""
    return (raw >> 21) + (raw & 0x1FFFFF) / 1e6


@dataclass(frozen=True, slots=True)
class OptionFields:
    """The decoded fields of one option, by their SDK names, in wire order.

    A read-only record for diagnostics and full-mode navdata: the fields sketchpilot
    flies on are typed (`Demo`); the rest of the 28 options have too many fields to
    be worth a class each.
    """

    name: str
    items: tuple[tuple[str, FieldValue], ...]

    def __getitem__(self, field: str) -> FieldValue:
        for key, value in self.items:
            if key == field:
                return value
        raise KeyError(f"option {self.name} has no field {field!r}")

    def names(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.items)


@dataclass(frozen=True, slots=True)
class NavdataOption:
    """One option as received: id, and its payload (the bytes after the 4-byte header)."""

    tag: int
    payload: bytes

    @property
    def name(self) -> str:
        if self.tag == 27:
            return _layout_for(27, len(self.payload)).name  # type: ignore[union-attr]
        return option_name(self.tag)

    @property
    def size(self) -> int:
        return len(self.payload) + OPTION_HEADER_SIZE

    def fields(self) -> OptionFields:
        """Decode the payload by the SDK layout of its id.

        Raises:
            NavdataError: the id is unknown, or the payload is shorter than its layout.
        """
        layout = _layout_for(self.tag, len(self.payload))
        if layout is None:
            raise NavdataError(f"navdata option id {self.tag} has no known layout")
        if len(self.payload) < layout.struct.size:
            raise NavdataError(
                f"navdata option {layout.name} has {len(self.payload)} payload bytes, "
                f"its layout needs {layout.struct.size}"
            )
        values = layout.struct.unpack_from(self.payload)
        items: list[tuple[str, FieldValue]] = []
        pos = 0
        for field, count in layout.fields:
            if count == 1:
                items.append((field, values[pos]))
            else:
                items.append((field, tuple(values[pos : pos + count])))
            pos += count
        return OptionFields(layout.name, tuple(items))

    @classmethod
    def from_fields(
        cls, tag: int, values: Mapping[str, FieldValue] | None = None, *, gps: bool = False
    ) -> NavdataOption:
        """An option with its SDK layout, the named fields set and every other field 0.

        gps: for id 27, the 216-byte GPS layout instead of the SDK's zimmu_3000.

        Raises:
            ValueError: an unknown id or field name, or a value that does not fit.
        """
        layout = _GPS if tag == 27 and gps else _layout_for(tag, 0)
        if layout is None:
            raise ValueError(f"navdata option id {tag} has no known layout")
        given = dict(values or {})
        flat: list[int | float] = []
        for field, count in layout.fields:
            value = given.pop(field, None)
            if value is None:
                items: tuple[int | float, ...] = (0,) * count
            else:
                items = value if isinstance(value, tuple) else (value,)
            if len(items) != count:
                raise ValueError(f"{layout.name}.{field} takes {count} values, got {len(items)}")
            flat.extend(items)
        if given:
            raise ValueError(f"option {layout.name} has no fields {sorted(given)}")
        try:
            payload = layout.struct.pack(*flat)
        except struct.error as exc:
            raise ValueError(f"option {layout.name}: {exc}") from None
        return cls(tag, payload)


def _mdeg_to_rad(value_mdeg: float) -> float:
    return math.radians(value_mdeg / 1000.0)


def _finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"Demo.{name} must be finite, got {value!r}")


_DEMO = _COMPILED[DEMO_TAG].struct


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
