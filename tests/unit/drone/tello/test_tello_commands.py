from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello.commands import (
    Reply,
    ReplyKind,
    TelloCommand,
    TelloCommandError,
    TelloReplyError,
    Verb,
    parse_reply,
)
from sketchpilot.errors import CommandRejected, MalformedPacket


def test_commands_encode_to_the_sdk_strings_with_no_terminator() -> None:
    assert cmds.command().encode() == b"command"
    assert cmds.takeoff().encode() == b"takeoff"
    assert cmds.land().encode() == b"land"
    assert cmds.emergency().encode() == b"emergency"
    assert cmds.stop().encode() == b"stop"
    assert cmds.streamon().encode() == b"streamon"
    assert cmds.streamoff().encode() == b"streamoff"
    assert cmds.battery().encode() == b"battery?"
    assert cmds.sdk().encode() == b"sdk?"
    assert cmds.speed().encode() == b"speed?"
    assert cmds.port(8890, 11111).encode() == b"port 8890 11111"


def test_rc_encodes_four_signed_integers_in_sdk_order() -> None:
    assert cmds.rc(0, 0, 0, 0).encode() == b"rc 0 0 0 0"
    assert cmds.rc(-100, 100, -5, 37).encode() == b"rc -100 100 -5 37"


def test_set_speed_sends_whole_centimetres_per_second() -> None:
    assert cmds.set_speed(0.5).encode() == b"speed 50"
    with pytest.raises(ValueError, match=r"10\.\.100"):
        cmds.set_speed(1.5)


@pytest.mark.parametrize(
    "args", [(101, 0, 0, 0), (0, -101, 0, 0), (0, 0, 0), (0, 0, 0, 0, 0), (0.5, 0, 0, 0)]
)
def test_rc_rejects_values_out_of_range_or_of_the_wrong_type(args: tuple[object, ...]) -> None:
    with pytest.raises(ValueError):
        TelloCommand(Verb.RC, args)  # type: ignore[arg-type]


def test_rc_rejects_booleans_as_stick_values() -> None:
    with pytest.raises(ValueError, match="integers"):
        cmds.rc(True, 0, 0, 0)


def test_commands_without_arguments_refuse_arguments() -> None:
    with pytest.raises(ValueError, match="takes 0"):
        TelloCommand(Verb.TAKEOFF, (1,))


def test_only_rc_and_emergency_go_without_waiting_for_a_reply() -> None:
    no_wait = {verb for verb in Verb if not TelloCommand(verb, _args_for(verb)).expects_reply}
    assert no_wait == {Verb.RC, Verb.EMERGENCY}


def _args_for(verb: Verb) -> tuple[int, ...]:
    return {Verb.RC: (0, 0, 0, 0), Verb.SPEED: (50,), Verb.PORT: (1, 2)}.get(verb, ())


def test_replies_parse_as_ok_error_with_reason_or_value() -> None:
    assert parse_reply(b"ok") == Reply(ReplyKind.OK)
    assert parse_reply(b"ok\r\n") == Reply(ReplyKind.OK)
    assert parse_reply(b"error") == Reply(ReplyKind.ERROR, "")
    assert parse_reply(b"error Not joystick\r\n") == Reply(ReplyKind.ERROR, "Not joystick")
    assert parse_reply(b"87\r\n") == Reply(ReplyKind.VALUE, "87")
    assert parse_reply(b"out of range") == Reply(ReplyKind.VALUE, "out of range")


@pytest.mark.parametrize("data", [b"", b"\r\n", b"\xff\xfeok", b"o\x01k", b"x" * 2000])
def test_garbage_replies_raise_the_reply_error(data: bytes) -> None:
    with pytest.raises(TelloReplyError):
        parse_reply(data)


def test_an_error_reply_raises_a_command_rejection_naming_the_command_and_reason() -> None:
    with pytest.raises(TelloCommandError, match="'takeoff': No valid imu") as info:
        parse_reply(b"error No valid imu").check(cmds.takeoff())
    assert isinstance(info.value, CommandRejected)
    assert info.value.reason == "No valid imu"


def test_read_replies_convert_to_si() -> None:
    assert cmds.parse_battery_pct(parse_reply(b"87\r\n")) == 87.0
    assert cmds.parse_speed_m_s(parse_reply(b"100.0")) == pytest.approx(1.0)
    assert cmds.parse_sdk_version(parse_reply(b"20")) == "20"


@pytest.mark.parametrize("data", [b"ok", b"error", b"-3", b"101", b"full"])
def test_bad_battery_replies_raise_the_reply_error(data: bytes) -> None:
    with pytest.raises(TelloReplyError):
        cmds.parse_battery_pct(parse_reply(data))


def test_replies_encode_back_to_what_a_tello_sends() -> None:
    assert Reply(ReplyKind.OK).encode() == b"ok"
    assert Reply(ReplyKind.ERROR).encode() == b"error"
    assert Reply(ReplyKind.ERROR, "Motor stop").encode() == b"error Motor stop"
    assert parse_reply(Reply(ReplyKind.VALUE, "20").encode()) == Reply(ReplyKind.VALUE, "20")


@given(st.binary(max_size=64))
def test_random_reply_bytes_raise_only_the_reply_error(data: bytes) -> None:
    try:
        reply = parse_reply(data)
    except MalformedPacket as exc:
        assert isinstance(exc, TelloReplyError)
    else:
        assert isinstance(reply.kind, ReplyKind)
