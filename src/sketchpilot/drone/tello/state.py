"""The Tello state string on UDP 8890, parsed into SI units (pure).

The drone sends ``key:value;`` pairs, then CR LF, about ten times a second once
``command`` succeeded (SDK 1.3/2.0 user guides). The fields depend on the firmware:
SDK 1.3 sends pitch..agz, SDK 2.0+ puts the mission-pad fields ``mid;x;y;z;mpry`` first.
The parser goes by key, never by position; keys it does not know are kept in `extra`.

Axes and units, as the Tello reports them (kept in the Tello's own axes here; the
mapping to sketchpilot's FLU body frame is in `sketchpilot.drone.tello.drone`):

- pitch, roll, yaw: degrees -> radians. The Tello's accelerometer reads agz ~ -1000 at
  rest (z down), so its axes are taken to be the aerospace FRD ones: roll right wing
  down, pitch nose up, yaw clockwise positive.
- vgx, vgy, vgz: the SDK does not state the unit; decimetres per second is what users
  report, and what sketchpilot assumes (`VELOCITY_UNIT_M_S`).
- agx, agy, agz: 0.001 g -> m/s^2. tof and h: cm -> m. baro: documented as cm, but its
  values are metres of barometric altitude (SDK 1.3 `baro?` says m), so metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.errors import MalformedPacket

STANDARD_GRAVITY_M_S2 = 9.80665
# Unit of vgx/vgy/vgz in m/s (assumed dm/s; see the module docstring).
VELOCITY_UNIT_M_S = 0.1
# The longest state string the SDK can produce is about 200 bytes.
MAX_STATE_BYTES = 1024

_INT_FIELDS = (
    "mid",
    "x",
    "y",
    "z",
    "pitch",
    "roll",
    "yaw",
    "vgx",
    "vgy",
    "vgz",
    "templ",
    "temph",
    "tof",
    "h",
    "bat",
    "time",
)
_FLOAT_FIELDS = ("baro", "agx", "agy", "agz")
# Present in every firmware's state string; a datagram without them is not state.
_REQUIRED = ("pitch", "roll", "yaw", "h", "bat")


class TelloStateError(MalformedPacket):
    """A datagram on the state port is not a Tello state string."""


@dataclass(frozen=True, slots=True)
class MissionPad:
    """Mission-pad fields (SDK 2.0+). mid: pad id 1-8, -1 none seen, -2 detection off."""

    mid: int
    x_m: float
    y_m: float
    z_m: float
    pitch_rad: float
    roll_rad: float
    yaw_rad: float

    @property
    def detected(self) -> bool:
        return self.mid > 0


@dataclass(frozen=True, slots=True)
class TelloState:
    """One state datagram in SI units, in the Tello's own FRD axes (module docstring).

    Fields the firmware did not send are 0 (velocities, temperatures, tof, baro, time,
    accelerations) or None (`mission_pad`). `extra` keeps unknown ``key:value`` pairs in
    the order received.

    Raises:
        ValueError: a field is not finite or battery_pct is outside 0..100.
    """

    pitch_rad: float
    roll_rad: float
    yaw_rad: float
    height_m: float
    battery_pct: float
    vgx_m_s: float = 0.0
    vgy_m_s: float = 0.0
    vgz_m_s: float = 0.0
    templ_c: float = 0.0
    temph_c: float = 0.0
    tof_m: float = 0.0
    baro_m: float = 0.0
    motor_time_s: float = 0.0
    agx_m_s2: float = 0.0
    agy_m_s2: float = 0.0
    agz_m_s2: float = 0.0
    mission_pad: MissionPad | None = None
    extra: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"TelloState.{name} must be finite, got {value!r}")
        if not 0.0 <= self.battery_pct <= 100.0:
            raise ValueError(f"battery_pct must be in 0..100, got {self.battery_pct}")


def _split(text: str) -> dict[str, str]:
    fields: dict[str, str] = {}
    for part in text.split(";"):
        part = part.strip()
        if not part:
            continue
        key, sep, value = part.partition(":")
        key = key.strip()
        if not sep or not key:
            raise TelloStateError(f"state field {part[:32]!r} is not key:value")
        if key in fields:
            raise TelloStateError(f"state field {key!r} appears twice")
        fields[key] = value.strip()
    return fields


def _number(fields: dict[str, str], key: str, *, integer: bool) -> float:
    raw = fields.get(key)
    if raw is None:
        return 0.0
    try:
        # Some firmware writes integers as "0.00"; accept a float where an int is due.
        value = float(int(raw)) if integer and raw.lstrip("-").isdigit() else float(raw)
    except ValueError as exc:
        raise TelloStateError(f"state field {key}:{raw[:32]!r} is not a number") from exc
    if not math.isfinite(value):
        raise TelloStateError(f"state field {key}:{raw!r} is not finite")
    return value


def _mpry(raw: str) -> tuple[float, float, float]:
    parts = raw.split(",")
    if len(parts) != 3:
        raise TelloStateError(f"mpry:{raw[:32]!r} is not three comma-separated numbers")
    try:
        p, r, y = (float(v) for v in parts)
    except ValueError as exc:
        raise TelloStateError(f"mpry:{raw[:32]!r} is not three numbers") from exc
    if not all(math.isfinite(v) for v in (p, r, y)):
        raise TelloStateError(f"mpry:{raw!r} is not finite")
    return p, r, y


def parse_state(data: bytes) -> TelloState:
    """Parse one state datagram.

    Raises:
        TelloStateError: not ASCII, not ``key:value;`` pairs (the last one ending in
            ``;`` too, so a truncated datagram is rejected), a number that does not
            parse, a required field (pitch, roll, yaw, h, bat) missing, or a battery
            level outside 0..100.
    """
    if len(data) > MAX_STATE_BYTES:
        raise TelloStateError(f"state datagram of {len(data)} bytes is too long")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        raise TelloStateError(f"state is not ASCII text: {data[:32]!r}") from exc
    text = text.strip("\r\n\x00 ")
    if not text.isprintable():
        raise TelloStateError(f"state has control characters: {text[:32]!r}")
    if not text.endswith(";"):
        # Every pair ends in ";" (SDK guide): without it the datagram was cut short.
        raise TelloStateError(f"state string does not end in ';' (truncated?): {text[-32:]!r}")
    fields = _split(text)
    missing = [key for key in _REQUIRED if key not in fields]
    if missing:
        raise TelloStateError(f"state string lacks {', '.join(missing)}: {text[:48]!r}")
    values = {key: _number(fields, key, integer=True) for key in _INT_FIELDS}
    values.update({key: _number(fields, key, integer=False) for key in _FLOAT_FIELDS})
    if not 0.0 <= values["bat"] <= 100.0:
        raise TelloStateError(f"battery level bat:{fields['bat']} is outside 0..100")
    pad = None
    if "mid" in fields:
        mp, mr, my = _mpry(fields["mpry"]) if "mpry" in fields else (0.0, 0.0, 0.0)
        pad = MissionPad(
            mid=int(values["mid"]),
            x_m=values["x"] / 100,
            y_m=values["y"] / 100,
            z_m=values["z"] / 100,
            pitch_rad=math.radians(mp),
            roll_rad=math.radians(mr),
            yaw_rad=math.radians(my),
        )
    known = {*_INT_FIELDS, *_FLOAT_FIELDS, "mpry"}
    g_per_unit = STANDARD_GRAVITY_M_S2 / 1000
    return TelloState(
        pitch_rad=math.radians(values["pitch"]),
        roll_rad=math.radians(values["roll"]),
        yaw_rad=math.radians(values["yaw"]),
        height_m=values["h"] / 100,
        battery_pct=values["bat"],
        vgx_m_s=values["vgx"] * VELOCITY_UNIT_M_S,
        vgy_m_s=values["vgy"] * VELOCITY_UNIT_M_S,
        vgz_m_s=values["vgz"] * VELOCITY_UNIT_M_S,
        templ_c=values["templ"],
        temph_c=values["temph"],
        tof_m=values["tof"] / 100,
        baro_m=values["baro"],
        motor_time_s=values["time"],
        agx_m_s2=values["agx"] * g_per_unit,
        agy_m_s2=values["agy"] * g_per_unit,
        agz_m_s2=values["agz"] * g_per_unit,
        mission_pad=pad,
        extra=tuple((k, v) for k, v in fields.items() if k not in known),
    )


def format_state(state: TelloState, *, mission_pad_fields: bool = True) -> bytes:
    """The datagram a Tello sends for `state` (for the emulator).

    Values are rounded to the wire's units (whole degrees, cm, dm/s, 0.01 m, 0.01 mg).
    mission_pad_fields: True for SDK 2.0+ firmware, which starts with ``mid;x;y;z;mpry``
    (without a mission pad, the "detection off" values mid -2 and x/y/z -200, as after
    ``moff``); False for SDK 1.3 firmware, which has none of them.
    """
    pad = state.mission_pad
    if not mission_pad_fields:
        head = ""
    elif pad is None:
        head = "mid:-2;x:-200;y:-200;z:-200;mpry:0,0,0;"
    else:
        mpry = ",".join(
            str(round(math.degrees(a))) for a in (pad.pitch_rad, pad.roll_rad, pad.yaw_rad)
        )
        head = (
            f"mid:{pad.mid};x:{round(pad.x_m * 100)};y:{round(pad.y_m * 100)};"
            f"z:{round(pad.z_m * 100)};mpry:{mpry};"
        )
    mg = 1000 / STANDARD_GRAVITY_M_S2
    body = (
        f"pitch:{round(math.degrees(state.pitch_rad))};"
        f"roll:{round(math.degrees(state.roll_rad))};"
        f"yaw:{round(math.degrees(state.yaw_rad))};"
        f"vgx:{round(state.vgx_m_s / VELOCITY_UNIT_M_S)};"
        f"vgy:{round(state.vgy_m_s / VELOCITY_UNIT_M_S)};"
        f"vgz:{round(state.vgz_m_s / VELOCITY_UNIT_M_S)};"
        f"templ:{round(state.templ_c)};temph:{round(state.temph_c)};"
        f"tof:{round(state.tof_m * 100)};h:{round(state.height_m * 100)};"
        f"bat:{round(state.battery_pct)};baro:{state.baro_m:.2f};"
        f"time:{round(state.motor_time_s)};"
        f"agx:{state.agx_m_s2 * mg:.2f};agy:{state.agy_m_s2 * mg:.2f};"
        f"agz:{state.agz_m_s2 * mg:.2f};"
    )
    extra = "".join(f"{k}:{v};" for k, v in state.extra)
    return (head + body + extra + "\r\n").encode("ascii")
