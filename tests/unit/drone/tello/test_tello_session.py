"""The command channel against a fake Tello, on simulated time (no sockets, no sleeps)."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from tello_outcomes import outcome

from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello.commands import TelloCommandError
from sketchpilot.drone.tello.session import (
    CommandDone,
    CommandFailed,
    Event,
    LinkDown,
    SessionPhase,
    StateReceived,
    TelloSession,
    TelloSessionConfig,
)
from sketchpilot.errors import CommandRejected, CommandTimeout, LinkLost

STATE = b"pitch:0;roll:0;yaw:0;vgx:0;vgy:0;vgz:0;templ:60;temph:62;tof:10;h:0;bat:90;\r\n"


@dataclass
class FakeTello:
    """Answers like a Tello: `answer` maps a command's text to its reply (None: silence).

    It lands by itself after 15 s without any datagram, as the SDK says a Tello does.
    """

    answer: Callable[[str], bytes | None] = lambda text: b"ok"
    sending_state: bool = True
    received: list[tuple[float, str]] = field(default_factory=list)
    last_command_s: float = 0.0
    auto_landed_at_s: float | None = None

    def on_datagram(self, data: bytes, now_s: float) -> bytes | None:
        text = data.decode("ascii")
        self.received.append((now_s, text))
        if now_s - self.last_command_s >= 15.0 and self.auto_landed_at_s is None:
            self.auto_landed_at_s = self.last_command_s + 15.0
        self.last_command_s = now_s
        if text.startswith("rc ") or text == "emergency":
            return None
        return self.answer(text)

    def texts(self) -> list[str]:
        return [text for _, text in self.received]


@dataclass
class Pair:
    """A session and a fake Tello joined by a perfect link, stepped in 10 ms ticks."""

    session: TelloSession
    tello: FakeTello
    now_s: float = 0.0
    events: list[Event] = field(default_factory=list)
    _next_state_s: float = 0.0

    def deliver(self) -> None:
        for datagram in self.session.datagrams_to_send():
            reply = self.tello.on_datagram(datagram, self.now_s)
            if reply is not None:
                self.events += self.session.on_reply(reply, self.now_s)
                self.deliver()

    def run(self, duration_s: float, tick_s: float = 0.01) -> None:
        end_s = self.now_s + duration_s
        while self.now_s < end_s - 1e-9:
            self.now_s = round(self.now_s + tick_s, 9)
            if self.tello.sending_state and self.now_s >= self._next_state_s:
                self._next_state_s = self.now_s + 0.1
                self.events += self.session.on_state(STATE, self.now_s)
            deadline = self.session.next_deadline_s()
            if deadline is not None and deadline <= self.now_s + 1e-9:
                self.events += self.session.on_timer(self.now_s)
                # A deadline still due after on_timer would make a transport spin.
                after = self.session.next_deadline_s()
                assert after is None or after > self.now_s, (after, self.now_s)
            self.deliver()

    def connect(self) -> None:
        self.session.connect(self.now_s)
        self.deliver()
        assert self.session.phase is SessionPhase.CONNECTED

    def request(self, command: cmds.TelloCommand) -> int:
        request_id = self.session.request(command, self.now_s)
        self.deliver()
        return request_id

    def outcome(self, request_id: int) -> CommandDone | CommandFailed:
        return outcome(self.events, request_id)


def make_pair(
    answer: Callable[[str], bytes | None] = lambda text: b"ok",
    config: TelloSessionConfig | None = None,
) -> Pair:
    return Pair(TelloSession(config), FakeTello(answer))


def test_connect_sends_command_and_is_connected_on_ok() -> None:
    pair = make_pair()
    pair.connect()
    assert pair.tello.texts() == ["command"]
    pair.run(1.0)
    states = [e for e in pair.events if isinstance(e, StateReceived)]
    assert len(states) == 10
    assert states[0].state.battery_pct == 90.0


def test_requests_before_connecting_are_rejected() -> None:
    session = TelloSession()
    with pytest.raises(CommandRejected, match="not connected"):
        session.request(cmds.takeoff(), 0.0)
    with pytest.raises(CommandRejected, match="not connected"):
        session.rc(0, 10, 0, 0, 0.0)


def test_rc_and_emergency_cannot_be_queued_as_requests() -> None:
    pair = make_pair()
    pair.connect()
    with pytest.raises(CommandRejected):
        pair.session.request(cmds.rc(0, 0, 0, 0), pair.now_s)
    with pytest.raises(CommandRejected):
        pair.session.request(cmds.emergency(), pair.now_s)


def test_only_one_command_is_in_flight_until_its_reply() -> None:
    silent_for_takeoff = make_pair(lambda text: None if text == "takeoff" else b"ok")
    pair = silent_for_takeoff
    pair.connect()
    pair.request(cmds.takeoff())
    pair.request(cmds.streamon())
    pair.run(1.0)
    assert pair.tello.texts() == ["command", "takeoff"]
    assert pair.session.busy


def test_a_lost_command_is_retried_then_times_out_after_7_s() -> None:
    pair = make_pair(lambda text: None if text == "streamon" else b"ok")
    pair.connect()
    t0 = pair.now_s
    streamon_id = pair.request(cmds.streamon())
    battery_id = pair.request(cmds.battery())
    pair.run(7.5)
    sends = [t - t0 for t, text in pair.tello.received if text == "streamon"]
    assert sends == pytest.approx([0.0, 7 / 3, 14 / 3], abs=0.011)
    failed = pair.outcome(streamon_id)
    assert isinstance(failed, CommandFailed)
    assert isinstance(failed.error, CommandTimeout)
    assert failed.error.timeout_s == 7.0
    # The next command goes once the first has failed.
    assert isinstance(pair.outcome(battery_id), CommandDone)
    battery_at = next(t for t, text in pair.tello.received if text == "battery?")
    assert battery_at - t0 == pytest.approx(7.0, abs=0.011)


def test_takeoff_has_a_20_s_deadline_and_is_sent_again_only_while_on_the_ground() -> None:
    pair = make_pair(lambda text: None if text == "takeoff" else b"ok")
    pair.connect()
    takeoff_id = pair.request(cmds.takeoff())
    pair.run(19.9)
    # The fake reports the ground all along: the take-off was lost, at a third and two
    # thirds of its deadline it goes again (a drone in the air would get none).
    sent = [t for t, text in pair.tello.received if text == "takeoff"]
    assert sent == pytest.approx([0.0, 20 / 3, 40 / 3], abs=0.011)
    assert not any(e for e in pair.events if isinstance(e, CommandFailed))
    pair.run(0.2)
    failed = pair.outcome(takeoff_id)
    assert isinstance(failed, CommandFailed) and isinstance(failed.error, CommandTimeout)
    assert failed.error.timeout_s == 20.0


def test_a_retry_that_gets_through_completes_the_command() -> None:
    answers = iter([b"ok", None, b"20"])
    pair = make_pair(lambda text: next(answers))
    pair.connect()
    sdk_id = pair.request(cmds.sdk())
    pair.run(3.0)
    done = pair.outcome(sdk_id)
    assert isinstance(done, CommandDone) and done.reply.text == "20"
    assert pair.tello.texts() == ["command", "sdk?", "sdk?"]


def test_an_unanswered_land_is_done_when_the_drone_reports_the_ground() -> None:
    pair = make_pair(lambda text: None if text == "land" else b"ok")
    pair.connect()
    land_id = pair.request(cmds.land())
    pair.run(7.5)
    # Its ok was lost: sent once, done at its next send time (a third of 7 s).
    assert pair.tello.texts().count("land") == 1
    assert isinstance(pair.outcome(land_id), CommandDone)


def test_an_error_reply_fails_the_command_with_its_reason() -> None:
    pair = make_pair(lambda text: b"error Not joystick" if text == "takeoff" else b"ok")
    pair.connect()
    failed = pair.outcome(pair.request(cmds.takeoff()))
    assert isinstance(failed, CommandFailed)
    assert isinstance(failed.error, TelloCommandError)
    assert failed.error.reason == "Not joystick"


def test_a_read_command_completes_with_its_value() -> None:
    pair = make_pair(lambda text: b"87\r\n" if text == "battery?" else b"ok")
    pair.connect()
    done = pair.outcome(pair.request(cmds.battery()))
    assert isinstance(done, CommandDone)
    assert cmds.parse_battery_pct(done.reply) == 87.0


def test_rc_goes_out_at_once_even_while_a_command_waits_for_its_reply() -> None:
    pair = make_pair(lambda text: None if text == "takeoff" else b"ok")
    pair.connect()
    pair.request(cmds.takeoff())
    pair.session.rc(0, 30, 0, 0, pair.now_s)
    pair.deliver()
    assert pair.tello.texts()[-2:] == ["takeoff", "rc 0 30 0 0"]


def test_rc_at_the_loop_rate_is_sent_at_that_rate_and_capped() -> None:
    pair = make_pair()
    pair.connect()
    start = len(pair.tello.received)
    for i in range(100):  # 100 Hz for 1 s, every value different
        pair.session.rc(0, i % 50, 0, 0, pair.now_s)
        pair.deliver()
        pair.run(0.01)
    rc_sent = [text for _, text in pair.tello.received[start:] if text.startswith("rc")]
    assert len(rc_sent) == 100
    # Faster than the cap: the newest value waits for the next slot.
    config = TelloSessionConfig(rc_max_rate_hz=20.0)
    capped = make_pair(config=config)
    capped.connect()
    start = len(capped.tello.received)
    for i in range(100):
        capped.session.rc(0, i % 50, 0, 0, capped.now_s)
        capped.deliver()
        capped.run(0.01)
    rc_capped = [t for t, text in capped.tello.received[start:] if text.startswith("rc")]
    assert 19 <= len(rc_capped) <= 21
    gaps = [b - a for a, b in itertools.pairwise(rc_capped)]
    assert min(gaps) >= 0.05 - 1e-9


def test_an_rc_setpoint_is_resent_and_expires_to_hover_when_not_refreshed() -> None:
    pair = make_pair()
    pair.connect()
    start = pair.now_s
    pair.session.rc(-20, 40, 0, 10, pair.now_s)
    pair.deliver()
    pair.run(2.0)
    rc_sent = [(t - start, text) for t, text in pair.tello.received if text.startswith("rc")]
    moving = [t for t, text in rc_sent if text == "rc -20 40 0 10"]
    hover = [t for t, text in rc_sent if text == "rc 0 0 0 0"]
    assert len(moving) == 5  # at 0.0, 0.1, 0.2, 0.3 and 0.4 s
    # Hover from 0.5 s, resent for as long again (one lost on a bad link would leave a
    # Tello flying its last sticks), then nothing.
    assert hover == pytest.approx([0.5, 0.6, 0.7, 0.8, 0.9], abs=0.011)
    assert rc_sent[-1][1] == "rc 0 0 0 0"


def test_stop_rc_ends_the_stream_without_sending_anything() -> None:
    pair = make_pair(lambda text: None if text == "land" else b"ok")
    pair.connect()
    pair.session.rc(0, 40, 0, 0, pair.now_s)
    pair.deliver()
    pair.run(0.2)
    pair.session.stop_rc()
    pair.request(cmds.land())
    pair.run(1.0)
    assert pair.tello.texts()[-1] == "land"  # no rc overlaps the land's reply


def test_keepalive_keeps_an_idle_tello_from_auto_landing() -> None:
    pair = make_pair()
    pair.connect()
    pair.run(60.0, tick_s=0.05)
    assert pair.tello.auto_landed_at_s is None
    times = [t for t, text in pair.tello.received if text == "battery?"]
    assert len(times) == 12
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert max(gaps) == pytest.approx(5.0, abs=0.051)


def test_without_the_keepalive_the_fake_tello_would_land() -> None:
    # The fake's auto-land is real: an idle link that sends nothing trips it.
    tello = FakeTello()
    tello.on_datagram(b"command", 0.0)
    tello.on_datagram(b"battery?", 16.0)
    assert tello.auto_landed_at_s == 15.0


def test_the_link_is_lost_when_state_stops_for_2_s() -> None:
    pair = make_pair(lambda text: None if text == "takeoff" else b"ok")
    pair.connect()
    pair.run(1.0)
    takeoff_id = pair.request(cmds.takeoff())
    pair.tello.sending_state = False
    last_state_s = pair.session.last_state_s
    pair.run(1.9)
    assert pair.session.phase is SessionPhase.CONNECTED
    pair.run(0.2)
    assert pair.session.phase is SessionPhase.LOST
    down = [e for e in pair.events if isinstance(e, LinkDown)]
    assert len(down) == 1 and down[0].silence_s == pytest.approx(2.0, abs=0.011)
    assert pair.now_s - last_state_s >= 2.0
    failed = pair.outcome(takeoff_id)
    assert isinstance(failed, CommandFailed) and isinstance(failed.error, LinkLost)
    with pytest.raises(LinkLost):
        pair.session.request(cmds.land(), pair.now_s)
    assert pair.session.next_deadline_s() is None


def test_no_state_at_all_after_connecting_is_a_lost_link() -> None:
    pair = make_pair()
    pair.tello.sending_state = False
    pair.connect()
    pair.run(2.1)
    assert pair.session.phase is SessionPhase.LOST


def test_emergency_jumps_the_queue_and_cancels_what_waits() -> None:
    pair = make_pair(lambda text: None if text == "takeoff" else b"ok")
    pair.connect()
    takeoff_id = pair.request(cmds.takeoff())
    land_id = pair.request(cmds.land())
    pair.session.rc(0, 50, 0, 0, pair.now_s)
    pair.events += pair.session.emergency(pair.now_s)
    pair.deliver()
    assert pair.tello.texts() == ["command", "takeoff", "rc 0 50 0 0", "emergency"]
    for request_id in (takeoff_id, land_id):
        failed = pair.outcome(request_id)
        assert isinstance(failed, CommandFailed)
        assert isinstance(failed.error, CommandRejected)
        assert "emergency" in str(failed.error)
    pair.run(1.0)
    # Nothing more is sent: no retries of the cancelled take-off, no rc stream.
    assert pair.tello.texts()[-1] == "emergency"


def test_a_late_reply_right_after_an_emergency_is_not_taken_for_the_next_command() -> None:
    pair = make_pair(lambda text: None if text == "takeoff" else b"ok")
    pair.connect()
    pair.request(cmds.takeoff())
    pair.session.emergency(pair.now_s)
    pair.deliver()
    battery_id = pair.session.request(cmds.battery(), pair.now_s)
    pair.deliver()
    assert "battery?" not in pair.tello.texts()  # held back in the quiet time
    pair.events += pair.session.on_reply(b"ok", pair.now_s + 0.1)  # the take-off's late ok
    assert pair.session.ignored_datagrams == 1
    pair.tello.answer = lambda text: b"80"
    pair.run(0.6)
    done = pair.outcome(battery_id)
    assert isinstance(done, CommandDone) and done.reply.text == "80"


def test_replies_with_nothing_in_flight_and_bad_state_are_counted_and_dropped() -> None:
    pair = make_pair()
    pair.connect()
    assert pair.session.on_reply(b"ok", pair.now_s) == []
    assert pair.session.on_state(b"ok", pair.now_s) == []
    assert pair.session.on_state(b"\xff\x00garbage", pair.now_s) == []
    assert pair.session.ignored_datagrams == 3


def test_a_garbled_reply_fails_the_command_in_flight() -> None:
    pair = make_pair(lambda text: b"\xff\xfe" if text == "sdk?" else b"ok")
    pair.connect()
    failed = pair.outcome(pair.request(cmds.sdk()))
    assert isinstance(failed, CommandFailed)
    assert isinstance(failed.error, cmds.TelloReplyError)


def test_an_unanswered_connect_times_out_and_may_be_tried_again() -> None:
    pair = make_pair(lambda text: None)
    connect_id = pair.session.connect(pair.now_s)
    pair.deliver()
    pair.run(7.1)
    failed = pair.outcome(connect_id)
    assert isinstance(failed, CommandFailed) and isinstance(failed.error, CommandTimeout)
    assert pair.session.phase is SessionPhase.IDLE
    pair.tello.answer = lambda text: b"ok"
    pair.connect()


def test_connect_twice_is_rejected() -> None:
    pair = make_pair()
    pair.connect()
    with pytest.raises(CommandRejected, match="already"):
        pair.session.connect(pair.now_s)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"reply_timeout_s": 0.0},
        {"takeoff_timeout_s": float("nan")},
        {"attempts": 0},
        {"attempts": 1.5},
        {"keepalive_interval_s": 15.0},
        {"link_timeout_s": -1.0},
        {"rc_max_rate_hz": "fast"},
    ],
)
def test_bad_session_timing_is_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        TelloSessionConfig(**kwargs)  # type: ignore[arg-type]


operations = st.lists(
    st.one_of(
        st.tuples(st.just("request"), st.sampled_from(["takeoff", "land", "battery?", "sdk?"])),
        st.tuples(st.just("rc"), st.integers(-100, 100)),
        st.tuples(st.just("emergency"), st.just(0)),
        st.tuples(st.just("wait"), st.integers(1, 300)),
        st.tuples(st.just("state"), st.booleans()),
    ),
    max_size=25,
)
answers = st.lists(st.sampled_from([b"ok", b"error", b"77", None, b"\xff"]), min_size=1)


@settings(max_examples=100, deadline=None)
@given(operations, answers)
@example(ops=[("request", "takeoff"), ("request", "takeoff")], replies=[None])
def test_every_request_ends_exactly_once_and_no_deadline_is_left_due(
    ops: list[tuple[str, object]], replies: list[bytes | None]
) -> None:
    script = iter(replies * 200)
    pair = make_pair()
    pair.connect()
    pair.tello.answer = lambda text: next(script, b"ok")
    requested: list[int] = []
    verbs = {
        "takeoff": cmds.takeoff,
        "land": cmds.land,
        "battery?": cmds.battery,
        "sdk?": cmds.sdk,
    }
    for op, arg in ops:
        if pair.session.phase is not SessionPhase.CONNECTED:
            break
        if op == "request":
            requested.append(pair.request(verbs[str(arg)]()))
        elif op == "rc":
            pair.session.rc(0, int(str(arg)), 0, 0, pair.now_s)
            pair.deliver()
        elif op == "emergency":
            pair.events += pair.session.emergency(pair.now_s)
            pair.deliver()
        elif op == "wait":
            pair.run(int(str(arg)) / 100)
        else:
            pair.tello.sending_state = bool(arg)

    # Requests wait their turn, so the last one may start only after every earlier one
    # has used up its deadline (20 s for a take-off): run past all of them.
    def ended_ids() -> list[int]:
        return [e.request_id for e in pair.events if isinstance(e, (CommandDone, CommandFailed))]

    for _ in range(len(requested) + 2):
        pair.run(25.0, tick_s=0.05)
        if all(request_id in ended_ids() for request_id in requested):
            break
    ended = ended_ids()
    for request_id in requested:
        assert ended.count(request_id) == 1, (request_id, ended)
