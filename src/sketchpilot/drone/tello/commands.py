"""Tello SDK commands and replies on UDP 8889 (pure: text in, text out).

Every command is one ASCII datagram with no terminator (Tello SDK 1.3/2.0 user guide;
DJITelloPy sends ``b"command"``). The drone answers each command in one datagram:
``ok``, ``error`` optionally followed by a reason (``error Not joystick``), or the value
of a read command (``battery?`` -> ``87``). Replies may end in CR LF.

Wire units live here only: distances and speeds in cm and cm/s, stick values in
percent. Everything that leaves this module is SI.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from sketchpilot.errors import CommandRejected, MalformedPacket

# Tello SDK endpoints (SDK guide, "Tello IP: 192.168.10.1, UDP port: 8889").
TELLO_HOST = "192.168.10.1"
CONTROL_UDP_PORT = 8889
STATE_UDP_PORT = 8890
VIDEO_UDP_PORT = 11111

RC_MAX = 100
# `speed x`: 10-100 cm/s (SDK guide).
SPEED_MIN_CM_S = 10
SPEED_MAX_CM_S = 100
# Longest reply we accept: the SDK's longest (`sn?`, `wifi?`, `attitude?`) fit easily.
MAX_REPLY_BYTES = 1024


class TelloReplyError(MalformedPacket):
    """The drone sent a reply that is not text, or not the value the command asks for."""


class TelloCommandError(CommandRejected):
    """The drone answered ``error`` (with its reason) to a command."""

    def __init__(self, command: str, reason: str) -> None:
        detail = f": {reason}" if reason else ""
        super().__init__(f"the Tello refused {command!r}{detail}")
        self.command = command
        self.reason = reason


class Verb(enum.Enum):
    """The SDK commands sketchpilot's driver sends (SDK names)."""

    COMMAND = "command"
    TAKEOFF = "takeoff"
    LAND = "land"
    EMERGENCY = "emergency"
    STOP = "stop"
    STREAMON = "streamon"
    STREAMOFF = "streamoff"
    RC = "rc"
    SPEED = "speed"
    PORT = "port"
    BATTERY = "battery?"
    SDK = "sdk?"
    SPEED_READ = "speed?"
    TIME = "time?"
    SN = "sn?"

    @property
    def is_read(self) -> bool:
        return self.value.endswith("?")


# How many integer arguments each verb takes, and their inclusive range.
_ARGS: dict[Verb, tuple[int, int, int]] = {
    Verb.RC: (4, -RC_MAX, RC_MAX),
    Verb.SPEED: (1, SPEED_MIN_CM_S, SPEED_MAX_CM_S),
    Verb.PORT: (2, 1, 65535),
}


@dataclass(frozen=True, slots=True)
class TelloCommand:
    """One SDK command: a verb and its integer arguments in wire units.

    Raises:
        ValueError: wrong number of arguments, a non-integer, or a value out of range.
    """

    verb: Verb
    args: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.verb, Verb):
            raise ValueError(f"verb must be a Verb, got {self.verb!r}")
        count, low, high = _ARGS.get(self.verb, (0, 0, 0))
        if len(self.args) != count:
            raise ValueError(f"{self.verb.value!r} takes {count} argument(s), got {len(self.args)}")
        for value in self.args:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{self.verb.value!r} arguments are integers, got {value!r}")
            if not low <= value <= high:
                raise ValueError(f"{self.verb.value!r} arguments are {low}..{high}, got {value}")

    @property
    def text(self) -> str:
        return " ".join([self.verb.value, *(str(a) for a in self.args)])

    def encode(self) -> bytes:
        """The datagram to send (ASCII, no terminator)."""
        return self.text.encode("ascii")

    @property
    def expects_reply(self) -> bool:
        """False for `rc` and `emergency`, which clients send without waiting.

        The SDK 2.0 guide lists ok/error for `rc`, but DJITelloPy and tello_ros never wait
        for one; `emergency` must not wait behind anything.
        """
        return self.verb not in (Verb.RC, Verb.EMERGENCY)

    @property
    def repeatable(self) -> bool:
        """False for ``takeoff`` and ``land``: they run for seconds before their reply,
        and a copy sent meanwhile is answered ``error`` (taken for the first's reply),
        so the session sends them again only when the heights say the first was lost."""
        return self.verb not in (Verb.TAKEOFF, Verb.LAND)


def command() -> TelloCommand:
    """Enter SDK mode (the first command; the state stream starts after it)."""
    return TelloCommand(Verb.COMMAND)


def takeoff() -> TelloCommand:
    return TelloCommand(Verb.TAKEOFF)


def land() -> TelloCommand:
    return TelloCommand(Verb.LAND)


def emergency() -> TelloCommand:
    """Stop the motors at once."""
    return TelloCommand(Verb.EMERGENCY)


def stop() -> TelloCommand:
    """Hover in place (SDK 2.0+)."""
    return TelloCommand(Verb.STOP)


def streamon() -> TelloCommand:
    return TelloCommand(Verb.STREAMON)


def streamoff() -> TelloCommand:
    return TelloCommand(Verb.STREAMOFF)


def rc(left_right_pct: int, forward_back_pct: int, up_down_pct: int, yaw_pct: int) -> TelloCommand:
    """Stick input, each -100..100: right, forward, up and clockwise are positive."""
    return TelloCommand(Verb.RC, (left_right_pct, forward_back_pct, up_down_pct, yaw_pct))


def set_speed(speed_m_s: float) -> TelloCommand:
    """`speed x`: the speed of the relative moves, 0.1-1.0 m/s (sent in whole cm/s)."""
    return TelloCommand(Verb.SPEED, (round(speed_m_s * 100),))


def port(state_port: int, video_port: int) -> TelloCommand:
    """`port s v` (SDK 2.0+): send state and video to these local ports instead."""
    return TelloCommand(Verb.PORT, (state_port, video_port))


def battery() -> TelloCommand:
    return TelloCommand(Verb.BATTERY)


def sdk() -> TelloCommand:
    return TelloCommand(Verb.SDK)


def speed() -> TelloCommand:
    return TelloCommand(Verb.SPEED_READ)


class ReplyKind(enum.Enum):
    OK = "ok"
    ERROR = "error"
    VALUE = "value"


@dataclass(frozen=True, slots=True)
class Reply:
    """One reply from the drone: ok, error (with its reason, maybe empty) or a value."""

    kind: ReplyKind
    text: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.kind, ReplyKind):
            raise ValueError(f"kind must be a ReplyKind, got {self.kind!r}")
        if self.kind is ReplyKind.OK and self.text:
            raise ValueError("an ok reply carries no text")

    @property
    def ok(self) -> bool:
        return self.kind is ReplyKind.OK

    def check(self, command: TelloCommand) -> Reply:
        """This reply, or `TelloCommandError` if the drone refused `command`."""
        if self.kind is ReplyKind.ERROR:
            raise TelloCommandError(command.text, self.text)
        return self

    def encode(self) -> bytes:
        """The datagram a Tello sends for this reply (used by the emulator)."""
        if self.kind is ReplyKind.OK:
            return b"ok"
        if self.kind is ReplyKind.ERROR:
            return f"error {self.text}".rstrip().encode("ascii")
        return self.text.encode("ascii")


def parse_reply(data: bytes) -> Reply:
    """Decode one reply datagram.

    Raises:
        TelloReplyError: not ASCII text, empty, or too long to be a Tello reply.
    """
    if len(data) > MAX_REPLY_BYTES:
        raise TelloReplyError(f"reply of {len(data)} bytes is longer than any Tello reply")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as exc:
        raise TelloReplyError(f"reply is not ASCII text: {data[:32]!r}") from exc
    text = text.strip("\r\n\x00 ")
    if not text:
        raise TelloReplyError("empty reply")
    if not text.isprintable():
        raise TelloReplyError(f"reply has control characters: {text[:32]!r}")
    if text.lower() == "ok":
        return Reply(ReplyKind.OK)
    if text.lower() == "error" or text.lower().startswith("error "):
        return Reply(ReplyKind.ERROR, text[6:].strip())
    return Reply(ReplyKind.VALUE, text)


def _value(reply: Reply, what: str) -> str:
    if reply.kind is not ReplyKind.VALUE:
        raise TelloReplyError(f"expected the {what}, got {reply.kind.value!r} {reply.text!r}")
    return reply.text


def parse_battery_pct(reply: Reply) -> float:
    """`battery?` -> percent, 0-100.

    Raises:
        TelloReplyError: the reply is not an integer in 0..100.
    """
    text = _value(reply, "battery level")
    try:
        value = int(text)
    except ValueError as exc:
        raise TelloReplyError(f"battery level is not an integer: {text!r}") from exc
    if not 0 <= value <= 100:
        raise TelloReplyError(f"battery level {value} is outside 0..100")
    return float(value)


def parse_speed_m_s(reply: Reply) -> float:
    """`speed?` -> the move speed in m/s (the drone answers cm/s, maybe with decimals).

    Raises:
        TelloReplyError: the reply is not a non-negative number.
    """
    text = _value(reply, "speed")
    try:
        value_cm_s = float(text)
    except ValueError as exc:
        raise TelloReplyError(f"speed is not a number: {text!r}") from exc
    if not 0.0 <= value_cm_s <= 1000.0:
        raise TelloReplyError(f"speed {value_cm_s} cm/s is not plausible")
    return value_cm_s / 100.0


def parse_sdk_version(reply: Reply) -> str:
    """`sdk?` -> the SDK version as the drone writes it (for example "20" or "30").

    Raises:
        TelloReplyError: the reply is not a short alphanumeric version.
    """
    text = _value(reply, "SDK version")
    if len(text) > 16 or not text.replace(".", "").isalnum():
        raise TelloReplyError(f"not an SDK version: {text!r}")
    return text
