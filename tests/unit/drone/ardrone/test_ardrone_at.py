from __future__ import annotations

import contextlib
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sketchpilot.drone.ardrone import at
from sketchpilot.drone.ardrone.at import (
    AtError,
    AtSequencer,
    Calib,
    Comwdg,
    Config,
    ConfigIds,
    Ctrl,
    Ftrim,
    Pcmd,
    PcmdMag,
    Ref,
    UnknownAt,
    encode,
    float_to_int32,
    int32_to_float,
    parse_command,
    parse_datagram,
)

# Float vectors: -0.8 and 0.5 are asserted by node-ar-drone, python-ardrone and
# turboshrimp; the rest follow from the IEEE-754 bit patterns.
FLOAT_VECTORS = [
    (-0.8, -1085485875),
    (0.5, 1056964608),
    (0.0, 0),
    (-0.0, 0),
    (0.1, 1036831949),
    (-0.1, -1110651699),
    (0.25, 1048576000),
    (0.3, 1050253722),
    (-0.5, -1090519040),
    (0.8, 1061997773),
    (1.0, 1065353216),
    (-1.0, -1082130432),
    (2.0, 1073741824),
    (3.0, 1077936128),
]


@pytest.mark.parametrize(("value", "expected"), FLOAT_VECTORS)
def test_floats_are_sent_as_their_float32_bits_read_as_a_signed_integer(
    value: float, expected: int
) -> None:
    assert float_to_int32(value) == expected


def test_non_finite_floats_are_refused() -> None:
    for value in (math.nan, math.inf, -math.inf, 1e39):
        with pytest.raises(ValueError):
            float_to_int32(value)


@pytest.mark.parametrize(
    ("command", "seq", "expected"),
    [
        (Ref(takeoff=True, always_on_bits=False), 7, b"AT*REF=7,512\r"),
        (Ref(emergency=True, always_on_bits=False), 7, b"AT*REF=7,256\r"),
        (Ref(always_on_bits=False), 7, b"AT*REF=7,0\r"),
        (Ref(), 1, b"AT*REF=1,290717696\r"),
        (Ref(takeoff=True), 1, b"AT*REF=1,290718208\r"),
        (Ref(emergency=True), 3, b"AT*REF=3,290717952\r"),
        (Pcmd(1, 0.0, 0.0, 0.5, 0.0), 7, b"AT*PCMD=7,1,0,0,1056964608,0\r"),
        (Pcmd(1, 0.0, 0.0, 0.0, -0.8), 7, b"AT*PCMD=7,1,0,0,0,-1085485875\r"),
        (Pcmd(1, -0.1, 0.0, 0.0, 0.3), 7, b"AT*PCMD=7,1,-1110651699,0,0,1050253722\r"),
        (Pcmd(1, 0.0, 0.8, 0.0, 0.0), 10, b"AT*PCMD=10,1,0,1061997773,0,0\r"),
        (Calib(0), 7, b"AT*CALIB=7,0\r"),
        (Calib(1), 7, b"AT*CALIB=7,1\r"),
        (Ftrim(), 7, b"AT*FTRIM=7\r"),
        (Comwdg(), 100, b"AT*COMWDG=100\r"),
        (
            Config("leds:leds_anim", f"9,{float_to_int32(2.0)},3"),
            8,
            b'AT*CONFIG=8,"leds:leds_anim","9,1073741824,3"\r',
        ),
        (
            Config("control:flight_anim", "8,2000"),
            7,
            b'AT*CONFIG=7,"control:flight_anim","8,2000"\r',
        ),
        (
            ConfigIds("ad1efdac", "992f7f4f", "510acf97"),
            4,
            b'AT*CONFIG_IDS=4,"ad1efdac","992f7f4f","510acf97"\r',
        ),
        (Ctrl(5), 9, b"AT*CTRL=9,5,0\r"),
        (
            PcmdMag(5, 0.0, 0.0, 0.0, 0.0, 0.5, 1.0),
            2,
            b"AT*PCMD_MAG=2,5,0,0,0,0,1056964608,1065353216\r",
        ),
        (UnknownAt("FOO", ("2", "3")), 1, b"AT*FOO=1,2,3\r"),
    ],
)
def test_commands_encode_to_the_strings_other_clients_send(
    command: at.AtCommand, seq: int, expected: bytes
) -> None:
    assert encode(command, seq) == expected
    parsed = parse_command(expected)
    assert parsed.seq == seq
    # Floats come back as float32 values: compare what they encode to.
    assert encode(parsed.command, seq) == expected
    assert type(parsed.command) is type(command)


def test_the_sequencer_numbers_every_command_from_one_and_packs_one_datagram() -> None:
    seq = AtSequencer()
    datagrams = seq.pack([Ref(), Pcmd.hover(), Comwdg()])
    assert datagrams == [b"AT*REF=1,290717696\rAT*PCMD=2,0,0,0,0,0\rAT*COMWDG=3\r"]
    assert seq.next_seq == 4
    seq.reset()
    assert seq.pack([Ftrim()]) == [b"AT*FTRIM=1\r"]


def test_the_sequencer_never_builds_a_datagram_over_1024_bytes() -> None:
    seq = AtSequencer()
    datagrams = seq.pack([Config("general:ardrone_name", "x" * 100)] * 30)
    assert len(datagrams) > 1
    assert all(len(d) <= 1024 for d in datagrams)
    assert sum(len(parse_datagram(d)) for d in datagrams) == 30


def test_a_datagram_with_lf_terminators_parses_like_the_guide_example() -> None:
    commands = parse_datagram(b"AT*PCMD=21625,1,0,0,0,0\nAT*REF=21626,290717696\n")
    assert [c.seq for c in commands] == [21625, 21626]
    assert commands[1].command == Ref()


@pytest.mark.parametrize(
    "line",
    [
        b"AT*REF=1",
        b"AT*REF=1,1,2",
        b"AT*PCMD=1,1,0,0,0",
        b'AT*PCMD=1,"1",0,0,0,0',
        b"AT*PCMD=1,1,1073741824,0,0,0",  # roll 2.0: outside [-1, 1]
        b"AT*PCMD=1,1,2143289344,0,0,0",  # NaN
        b"AT*CONFIG=1,general:navdata_demo,TRUE",
        b'AT*CONFIG=1,"nocolon","TRUE"',
        b"AT*FTRIM=1,2",
        b"at*ref=1,0",
        b"AT*REF=,0",
        b"AT*REF=99999999999,0",
        b"hello",
    ],
)
def test_malformed_commands_raise_at_error(line: bytes) -> None:
    with pytest.raises(AtError):
        parse_command(line)


def test_invalid_command_fields_are_refused_before_sending() -> None:
    with pytest.raises(ValueError):
        Pcmd(1, 1.5, 0, 0, 0)
    with pytest.raises(ValueError):
        Pcmd(1, math.nan, 0, 0, 0)
    with pytest.raises(ValueError):
        Config("general:name", 'say "hi"')
    with pytest.raises(ValueError):
        encode(Ftrim(), -1)


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.binary(max_size=1100))
def test_random_bytes_raise_only_at_error(data: bytes) -> None:
    with contextlib.suppress(AtError):
        parse_datagram(data)


@settings(deadline=None)  # no time limit: CI machines are shared
@given(
    st.lists(
        st.one_of(
            st.builds(Ref, st.booleans(), st.booleans(), st.booleans()),
            st.builds(
                Pcmd,
                st.integers(0, 7),
                *[st.floats(-1, 1, width=32)] * 4,
            ),
            st.builds(Ctrl, st.integers(0, 6)),
            st.builds(Calib, st.integers(0, 3)),
            st.just(Comwdg()),
            st.just(Ftrim()),
            st.builds(Config, st.just("control:outdoor"), st.sampled_from(["TRUE", "FALSE"])),
        ),
        max_size=20,
    )
)
def test_encode_then_parse_gives_the_same_commands(commands: list[at.AtCommand]) -> None:
    seq = AtSequencer(first_seq=5)
    parsed = [c for d in seq.pack(commands) for c in parse_datagram(d)]
    assert [c.command for c in parsed] == [
        Pcmd(c.flags, *(v + 0.0 for v in (c.roll, c.pitch, c.gaz, c.yaw)))
        if isinstance(c, Pcmd)
        else c
        for c in commands
    ]
    assert [c.seq for c in parsed] == list(range(5, 5 + len(commands)))


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.integers(-(2**31), 2**31 - 1))
def test_float_bits_round_trip_for_every_finite_float32(bits: int) -> None:
    value = int32_to_float(bits)
    if math.isfinite(value) and value != 0.0:
        assert float_to_int32(value) == bits
