"""AT commands (UDP 5556): encoding, parsing and sequence numbers. Pure.

Each command is `AT*NAME=<seq>[,arg]...` followed by a carriage return. Integers are
decimal, strings are double-quoted with no escaping, and floats travel as the
IEEE-754 single-precision bit pattern read as a signed 32-bit integer (the SDK's
`*(int*)&f`), so 0.8 is sent as `1061997773` and -0.8 as `-1085485875`.

Several commands may share a datagram (never split one across two); a datagram holds at
most 1024 characters, or the drone drops it whole.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from sketchpilot.errors import MalformedPacket

MAX_DATAGRAM_BYTES = 1024

# AT*REF bits (SDK config.h / ardrone_input.c): the legacy 2-bit trim fields hold
# "value + 1" and are neutral at 1, which sets bits 18, 20, 22, 24 and 28 in every REF
# the SDK sends.
REF_ALWAYS_ON = 0x11540000
REF_EMERGENCY_BIT = 1 << 8  # UI_BIT_SELECT: emergency toggle
REF_TAKEOFF_BIT = 1 << 9  # UI_BIT_START: 1 = take off / keep flying, 0 = land

# AT*PCMD flag bits (ardrone_api.h ARDRONE_PROGRESSIVE_CMD_FLAG).
PCMD_PROGRESSIVE = 1 << 0
PCMD_COMBINED_YAW = 1 << 1
PCMD_MAGNETO = 1 << 2

# AT*CTRL modes (ardrone_api.h ARDRONE_CONTROL_MODE).
CTRL_NO_CONTROL_MODE = 0
CTRL_CFG_GET_CONTROL_MODE = 4
CTRL_ACK_CONTROL_MODE = 5
CTRL_CUSTOM_CFG_GET_CONTROL_MODE = 6

DEFAULT_CONFIG_ID = "00000000"

_INT32_MIN = -(2**31)
_INT32_MAX = 2**31 - 1
_UINT32_MAX = 2**32 - 1


class AtError(MalformedPacket):
    """Bytes that are not a well-formed AT command."""


def float_to_int32(value: float) -> int:
    """The AT encoding of a float: its float32 bit pattern as a signed int32.

    -0.0 is sent as 0 (its bit pattern, -2147483648, means the same to the drone but
    reads as an error to a human). Raises ValueError for NaN or infinity.
    """
    if not math.isfinite(value):
        raise ValueError(f"AT float argument must be finite, got {value!r}")
    if value == 0.0:
        return 0
    try:
        packed = struct.pack("<f", value)
    except OverflowError:
        raise ValueError(f"AT float argument {value!r} does not fit a float32") from None
    return int(struct.unpack("<i", packed)[0])


def int32_to_float(value: int) -> float:
    """Inverse of `float_to_int32`. Raises ValueError outside the int32 range."""
    if not _INT32_MIN <= value <= _INT32_MAX:
        raise ValueError(f"{value} is not a 32-bit signed integer")
    return float(struct.unpack("<f", struct.pack("<i", value))[0])


def _check_fraction(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or not -1.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a finite fraction in [-1, 1], got {value!r}")


def _check_int(name: str, value: int, low: int = _INT32_MIN, high: int = _INT32_MAX) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {value}")


def _check_string(name: str, value: str) -> None:
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    # No escaping exists in the AT syntax: a quote or a line end would end the argument.
    if any(c in value for c in '"\r\n') or not value.isascii():
        raise ValueError(f"{name} must be ASCII without quotes or line breaks, got {value!r}")


@dataclass(frozen=True, slots=True)
class Ref:
    """AT*REF: take off / keep flying (`takeoff`), land (not `takeoff`), emergency toggle."""

    takeoff: bool = False
    emergency: bool = False
    always_on_bits: bool = True

    @property
    def value(self) -> int:
        bits = REF_ALWAYS_ON if self.always_on_bits else 0
        if self.takeoff:
            bits |= REF_TAKEOFF_BIT
        if self.emergency:
            bits |= REF_EMERGENCY_BIT
        return bits

    @classmethod
    def from_value(cls, value: int) -> Ref:
        return cls(
            takeoff=bool(value & REF_TAKEOFF_BIT),
            emergency=bool(value & REF_EMERGENCY_BIT),
            always_on_bits=(value & REF_ALWAYS_ON) == REF_ALWAYS_ON,
        )


@dataclass(frozen=True, slots=True)
class Pcmd:
    """AT*PCMD in the drone's own signs, each axis a fraction in [-1, 1].

    roll > 0 banks right, pitch < 0 is nose down (moves forward), gaz > 0 climbs,
    yaw > 0 turns clockwise seen from above. Without the PCMD_PROGRESSIVE flag the
    drone ignores the axes and hovers.
    """

    flags: int = 0
    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        _check_int("PCMD flags", self.flags, 0, _UINT32_MAX)
        for name in ("roll", "pitch", "gaz", "yaw"):
            _check_fraction(f"PCMD {name}", getattr(self, name))

    @classmethod
    def hover(cls) -> Pcmd:
        return cls()

    @property
    def progressive(self) -> bool:
        return bool(self.flags & PCMD_PROGRESSIVE)


@dataclass(frozen=True, slots=True)
class PcmdMag:
    """AT*PCMD_MAG: PCMD plus magnetometer heading psi and its accuracy, in [-1, 1]."""

    flags: int = 0
    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0
    psi: float = 0.0
    psi_accuracy: float = 0.0

    def __post_init__(self) -> None:
        _check_int("PCMD_MAG flags", self.flags, 0, _UINT32_MAX)
        for name in ("roll", "pitch", "gaz", "yaw", "psi", "psi_accuracy"):
            _check_fraction(f"PCMD_MAG {name}", getattr(self, name))

    def as_pcmd(self) -> Pcmd:
        return Pcmd(self.flags, self.roll, self.pitch, self.gaz, self.yaw)


@dataclass(frozen=True, slots=True)
class Ftrim:
    """AT*FTRIM: flat trim (the drone lies level; on the ground only)."""


@dataclass(frozen=True, slots=True)
class Calib:
    """AT*CALIB: calibrate a device (0 = magnetometer; in flight only)."""

    device: int = 0

    def __post_init__(self) -> None:
        _check_int("CALIB device", self.device)


@dataclass(frozen=True, slots=True)
class Config:
    """AT*CONFIG: set configuration `key` (e.g. "control:outdoor") to `value`."""

    key: str
    value: str

    def __post_init__(self) -> None:
        _check_string("CONFIG key", self.key)
        _check_string("CONFIG value", self.value)
        if ":" not in self.key:
            raise ValueError(f'CONFIG key must be "section:name", got {self.key!r}')


@dataclass(frozen=True, slots=True)
class ConfigIds:
    """AT*CONFIG_IDS: the session, user and application ids for the next CONFIG."""

    session: str = DEFAULT_CONFIG_ID
    user: str = DEFAULT_CONFIG_ID
    application: str = DEFAULT_CONFIG_ID

    def __post_init__(self) -> None:
        for name in ("session", "user", "application"):
            _check_string(f"CONFIG_IDS {name}", getattr(self, name))


@dataclass(frozen=True, slots=True)
class Comwdg:
    """AT*COMWDG: reset the communication watchdog."""


@dataclass(frozen=True, slots=True)
class Ctrl:
    """AT*CTRL: control-thread mode (5 = ACK_CONTROL_MODE clears the ACK bit)."""

    mode: int
    arg: int = 0

    def __post_init__(self) -> None:
        _check_int("CTRL mode", self.mode)
        _check_int("CTRL argument", self.arg)


@dataclass(frozen=True, slots=True)
class UnknownAt:
    """A well-formed command this codec does not interpret (AT*LED, AT*ANIM, ...)."""

    name: str
    args: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Z0-9_]+", self.name):
            raise ValueError(f"AT command name must be A-Z, 0-9 or _, got {self.name!r}")
        for arg in self.args:
            if not re.fullmatch(r'-?\d{1,10}|"[\x20\x21\x23-\x7e]*"', arg):
                raise ValueError(f"raw AT argument must be an integer or a quoted string: {arg!r}")


AtCommand = Ref | Pcmd | PcmdMag | Ftrim | Calib | Config | ConfigIds | Comwdg | Ctrl | UnknownAt

_Arg = int | float | str


def _args(command: AtCommand) -> tuple[str, tuple[_Arg, ...]]:
    match command:
        case Ref():
            return "REF", (command.value,)
        case Pcmd():
            return "PCMD", (command.flags, command.roll, command.pitch, command.gaz, command.yaw)
        case PcmdMag():
            c = command
            return "PCMD_MAG", (c.flags, c.roll, c.pitch, c.gaz, c.yaw, c.psi, c.psi_accuracy)
        case Ftrim():
            return "FTRIM", ()
        case Calib():
            return "CALIB", (command.device,)
        case Config():
            return "CONFIG", (command.key, command.value)
        case ConfigIds():
            return "CONFIG_IDS", (command.session, command.user, command.application)
        case Comwdg():
            return "COMWDG", ()
        case Ctrl():
            return "CTRL", (command.mode, command.arg)
        case UnknownAt():
            return command.name, command.args
    raise TypeError(f"not an AT command: {command!r}")  # pragma: no cover


def _format_arg(arg: _Arg) -> str:
    if isinstance(arg, str):
        return f'"{arg}"'
    if isinstance(arg, float):
        return str(float_to_int32(arg))
    return str(arg)


def encode(command: AtCommand, seq: int) -> bytes:
    """One command with sequence number `seq`, terminated by CR.

    Raises ValueError for a sequence number outside [0, 2**32 - 1].
    """
    _check_int("AT sequence number", seq, 0, _UINT32_MAX)
    name, args = _args(command)
    if isinstance(command, UnknownAt):
        # Raw arguments are sent as given (they were parsed from the wire).
        text = "".join("," + a for a in command.args)
    else:
        text = "".join("," + _format_arg(a) for a in args)
    return f"AT*{name}={seq}{text}\r".encode("ascii")


@dataclass(frozen=True, slots=True)
class SequencedCommand:
    """A parsed command with the sequence number it carried."""

    seq: int
    command: AtCommand


class AtSequencer:
    """Numbers commands and packs them into datagrams.

    The drone executes a command only if its number is greater than the last one it
    accepted, and number 1 resets its counter, so a new link starts at 1.
    """

    def __init__(self, first_seq: int = 1) -> None:
        _check_int("first sequence number", first_seq, 0, _UINT32_MAX)
        self._next = first_seq

    @property
    def next_seq(self) -> int:
        return self._next

    def reset(self) -> None:
        self._next = 1

    def pack(self, commands: Iterable[AtCommand]) -> list[bytes]:
        """Encode commands in order into as few datagrams of at most 1024 bytes as fit."""
        datagrams: list[bytes] = []
        current = b""
        for command in commands:
            line = encode(command, self._next)
            self._next = self._next + 1 if self._next < _UINT32_MAX else 1
            if len(current) + len(line) > MAX_DATAGRAM_BYTES:
                datagrams.append(current)
                current = b""
            current += line
        if current:
            datagrams.append(current)
        return datagrams


# A command name is upper-case letters, digits and underscores; arguments are integers
# or quoted strings. The guide shows LF terminators, so a parser accepts CR, LF or both.
_COMMAND_RE = re.compile(
    rb'AT\*([A-Z0-9_]+)=(\d{1,10})((?:,(?:-?\d{1,10}|"[\x20\x21\x23-\x7e]*"))*)'
)
_ARG_RE = re.compile(rb',(-?\d{1,10}|"[\x20\x21\x23-\x7e]*")')


def split_commands(datagram: bytes) -> list[bytes]:
    """The commands of a datagram, without their terminators (empty lines dropped)."""
    if len(datagram) > MAX_DATAGRAM_BYTES:
        raise AtError(f"AT datagram of {len(datagram)} bytes exceeds {MAX_DATAGRAM_BYTES}")
    lines = datagram.replace(b"\r\n", b"\r").replace(b"\n", b"\r").split(b"\r")
    return [line for line in lines if line]


def _int_arg(name: str, raw: str) -> int:
    if raw.startswith('"'):
        raise AtError(f"AT*{name}: expected an integer argument, got {raw}")
    value = int(raw)
    if not _INT32_MIN <= value <= _UINT32_MAX:
        raise AtError(f"AT*{name}: argument {raw} does not fit 32 bits")
    return value


def _float_arg(name: str, raw: str) -> float:
    value = _int_arg(name, raw)
    if value > _INT32_MAX:
        value -= 2**32
    result = int32_to_float(value)
    if not math.isfinite(result):
        raise AtError(f"AT*{name}: float argument {raw} is not finite")
    return result


def _str_arg(name: str, raw: str) -> str:
    if not raw.startswith('"'):
        raise AtError(f"AT*{name}: expected a quoted string argument, got {raw}")
    return raw[1:-1]


def _expect(name: str, args: Sequence[str], count: int) -> None:
    if len(args) != count:
        raise AtError(f"AT*{name} takes {count} arguments, got {len(args)}")


def _fractions(name: str, raws: Sequence[str]) -> list[float]:
    values = [_float_arg(name, raw) for raw in raws]
    for value in values:
        if not -1.0 <= value <= 1.0:
            raise AtError(f"AT*{name}: axis value {value:g} is outside [-1, 1]")
    return values


def _build(name: str, args: Sequence[str]) -> AtCommand:
    try:
        match name:
            case "REF":
                _expect(name, args, 1)
                return Ref.from_value(_int_arg(name, args[0]) & _UINT32_MAX)
            case "PCMD":
                _expect(name, args, 5)
                flags = _int_arg(name, args[0]) & _UINT32_MAX
                return Pcmd(flags, *_fractions(name, args[1:]))
            case "PCMD_MAG":
                _expect(name, args, 7)
                flags = _int_arg(name, args[0]) & _UINT32_MAX
                return PcmdMag(flags, *_fractions(name, args[1:]))
            case "FTRIM":
                _expect(name, args, 0)
                return Ftrim()
            case "CALIB":
                _expect(name, args, 1)
                return Calib(_int_arg(name, args[0]))
            case "CONFIG":
                _expect(name, args, 2)
                return Config(_str_arg(name, args[0]), _str_arg(name, args[1]))
            case "CONFIG_IDS":
                _expect(name, args, 3)
                return ConfigIds(*(_str_arg(name, a) for a in args))
            case "COMWDG":
                _expect(name, args, 0)
                return Comwdg()
            case "CTRL":
                # The SDK always sends a second argument; accept its absence too.
                if len(args) not in (1, 2):
                    raise AtError(f"AT*CTRL takes 1 or 2 arguments, got {len(args)}")
                values = [_int_arg(name, a) for a in args]
                if values[0] > _INT32_MAX or (len(values) > 1 and values[1] > _INT32_MAX):
                    raise AtError("AT*CTRL arguments must be signed 32-bit integers")
                return Ctrl(*values)
    except ValueError as exc:
        raise AtError(f"AT*{name}: {exc}") from None
    return UnknownAt(name, tuple(args))


def parse_command(line: bytes) -> SequencedCommand:
    """One command (with or without its terminator). Raises AtError if malformed."""
    match = _COMMAND_RE.fullmatch(line.rstrip(b"\r\n"))
    if match is None:
        raise AtError(f"not a well-formed AT command: {line[:60]!r}")
    name = match.group(1).decode("ascii")
    seq = int(match.group(2))
    if seq > _UINT32_MAX:
        raise AtError(f"AT*{name}: sequence number {seq} does not fit 32 bits")
    raw_args = [m.decode("ascii") for m in _ARG_RE.findall(match.group(3))]
    return SequencedCommand(seq, _build(name, raw_args))


def parse_datagram(datagram: bytes) -> list[SequencedCommand]:
    """Every command of a datagram. Raises AtError if any of them is malformed."""
    return [parse_command(line) for line in split_commands(datagram)]
