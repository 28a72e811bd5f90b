"""The driver session paired with the drone-side peer over a simulated link and clock."""

from __future__ import annotations

import itertools
import random
from collections.abc import Callable
from dataclasses import dataclass, field

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.ardrone.at import (
    Calib,
    Comwdg,
    Config,
    Ctrl,
    Ftrim,
    Pcmd,
    Ref,
    parse_datagram,
)
from sketchpilot.drone.ardrone.config import ArdroneConfig
from sketchpilot.drone.ardrone.navdata import ArdroneState, parse_navdata
from sketchpilot.drone.ardrone.peer import ArdronePeer, FlightIntent
from sketchpilot.drone.ardrone.session import (
    NAVDATA_WAKE,
    ArdroneSession,
    BadNavdata,
    ConfigFailed,
    Connected,
    Event,
    LinkDown,
    Phase,
    StateChanged,
)
from sketchpilot.errors import CommandRejected

STEP_S = 0.005
NAVDATA_PERIOD_S = 1 / 15


@dataclass
class FakeAircraft:
    """Follows the peer's intents with fixed transition times."""

    state: DroneState = DroneState.LANDED
    since_s: float = 0.0
    commands: list[Pcmd] = field(default_factory=list)

    def apply(self, intent: FlightIntent, now_s: float) -> None:
        if intent.emergency_toggles % 2:
            emergency = self.state is DroneState.EMERGENCY
            self._go(DroneState.LANDED if emergency else DroneState.EMERGENCY, now_s)
        if intent.takeoffs and self.state is DroneState.LANDED:
            self._go(DroneState.TAKING_OFF, now_s)
        if (intent.landings or intent.land_now) and self.state.airborne:
            self._go(DroneState.LANDING, now_s)
        if now_s - self.since_s > 0.5:
            if self.state is DroneState.TAKING_OFF:
                self._go(DroneState.HOVERING, now_s)
            elif self.state is DroneState.LANDING:
                self._go(DroneState.LANDED, now_s)
        self.commands.append(intent.pcmd)

    def _go(self, state: DroneState, now_s: float) -> None:
        self.state, self.since_s = state, now_s

    def telemetry(self, now_s: float) -> Telemetry:
        altitude = 1.0 if self.state.airborne else 0.0
        return Telemetry(now_s, self.state, battery_pct=80.0, altitude_m=altitude)


@dataclass
class Pair:
    """A session and a peer joined by a link that can drop traffic, on one clock."""

    session: ArdroneSession
    peer: ArdronePeer
    aircraft: FakeAircraft = field(default_factory=FakeAircraft)
    now_s: float = 0.0
    woken: bool = False
    navdata_up: bool = True
    has_state: bool = True  # False: the drone reports no state (no demo option)
    at_up: bool = True
    at_filter: Callable[[bytes], bool] = lambda _d: True
    at_log: list[tuple[float, bytes]] = field(default_factory=list)
    wakes: list[float] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    _next_navdata_s: float = 0.0

    def _poll_session(self) -> None:
        out = self.session.poll(self.now_s)
        for datagram in out.navdata:
            assert datagram == NAVDATA_WAKE
            self.wakes.append(self.now_s)
            self.woken = True
        for datagram in out.at:
            assert len(datagram) <= 1024
            self.at_log.append((self.now_s, datagram))
            if self.at_up and self.at_filter(datagram):
                self.peer.receive_at(datagram, self.now_s)
        self.events += self.session.events()

    def run(self, duration_s: float) -> None:
        end = self.now_s + duration_s
        while self.now_s < end - 1e-9:
            self.now_s += STEP_S
            if self.now_s >= self.session.next_deadline_s():
                self._poll_session()
            self.aircraft.apply(self.peer.poll(self.now_s), self.now_s)
            if self.woken and self.now_s >= self._next_navdata_s:
                self._next_navdata_s = self.now_s + NAVDATA_PERIOD_S
                telemetry = self.aircraft.telemetry(self.now_s) if self.has_state else None
                packet = self.peer.navdata(telemetry, self.now_s)
                if self.navdata_up:
                    self.session.receive_navdata(packet, self.now_s)
                    self._poll_session()

    def commands_between(self, start_s: float, end_s: float) -> list[object]:
        return [
            c.command for t, d in self.at_log if start_s <= t < end_s for c in parse_datagram(d)
        ]

    def connect(self, within_s: float = 1.5) -> None:
        self.run(within_s)
        assert self.session.ready, self.session.phase


def make_pair(**config: object) -> Pair:
    return Pair(ArdroneSession(ArdroneConfig(**config), 0.0), ArdronePeer(0.0))  # type: ignore[arg-type]


def test_the_handshake_wakes_navdata_configures_every_key_and_trims() -> None:
    pair = make_pair()
    assert pair.session.phase is Phase.WAKING
    pair.connect()
    assert pair.wakes[0] == pytest.approx(STEP_S)
    assert pair.peer.demo_mode
    for key, value in ArdroneConfig().config_items():
        assert pair.peer.config[key] == value
    sent = pair.commands_between(0.0, pair.now_s)
    configs = [c for c in sent if isinstance(c, Config)]
    assert configs[0] == Config("general:navdata_demo", "TRUE")
    assert len(configs) == len(ArdroneConfig().config_items())  # each sent once, all acked
    assert Ctrl(5) in sent
    assert sum(isinstance(c, Ftrim) for c in sent) == 1
    connected = [e for e in pair.events if isinstance(e, Connected)]
    assert len(connected) == 1 and connected[0].time_s < 1.5
    assert pair.session.state is DroneState.LANDED


def test_ref_and_pcmd_go_out_every_30_ms() -> None:
    pair = make_pair()
    pair.connect()
    start = pair.now_s
    pair.run(1.0)
    times = [t for t, _ in pair.at_log if t >= start]
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert 30 <= len(times) <= 36
    assert max(gaps) <= 0.03 + STEP_S + 1e-9
    for _, datagram in pair.at_log[-10:]:
        kinds = [type(c.command) for c in parse_datagram(datagram)]
        assert kinds[:2] == [Ref, Pcmd]


def test_take_off_fly_and_land_through_the_peer() -> None:
    pair = make_pair()
    pair.connect()
    pair.session.takeoff(pair.now_s)
    pair.run(1.0)
    assert pair.session.state is DroneState.HOVERING
    assert any(isinstance(e, StateChanged) and e.new is DroneState.TAKING_OFF for e in pair.events)
    pair.session.set_command(Command(pitch=0.5, roll=0.25), pair.now_s)
    pair.run(0.05)
    assert pair.aircraft.commands[-1] == Pcmd(1, -0.25, -0.5, 0.0, 0.0)
    pair.session.land(pair.now_s)
    pair.run(1.0)
    assert pair.session.state is DroneState.LANDED


def test_a_command_not_refreshed_expires_to_hover() -> None:
    pair = make_pair(command_timeout_s=0.2)
    pair.connect()
    pair.session.takeoff(pair.now_s)
    pair.run(1.0)
    pair.session.set_command(Command(yaw_rate=0.5), pair.now_s)
    t0 = pair.now_s
    pair.run(0.5)
    pcmds = [
        (t, c.command)
        for t, d in pair.at_log
        if t > t0
        for c in parse_datagram(d)
        if isinstance(c.command, Pcmd)
    ]
    flying = [t for t, p in pcmds if p.progressive]
    assert flying and max(flying) - t0 <= 0.2 + 1e-9
    assert not pcmds[-1][1].progressive
    assert pcmds[-1][1] == Pcmd.hover()


def test_commands_are_hover_until_the_drone_is_airborne() -> None:
    pair = make_pair()
    pair.connect()
    pair.session.set_command(Command(pitch=1.0), pair.now_s)
    pair.run(0.1)
    assert all(not p.progressive for p in pair.aircraft.commands[-10:])


def test_comwdg_is_sent_while_the_drone_reports_its_watchdog() -> None:
    pair = make_pair()
    pair.connect()
    assert not any(isinstance(c, Comwdg) for c in pair.commands_between(1.0, pair.now_s))
    pair.at_up = False  # the drone hears nothing for 0.3 s: it sets bit 30
    pair.run(0.3)
    assert pair.session.navdata is not None
    assert ArdroneState.COM_WATCHDOG in pair.session.navdata.state
    pair.at_up = True
    t0 = pair.now_s
    pair.run(0.3)
    assert any(isinstance(c, Comwdg) for c in pair.commands_between(t0, pair.now_s))
    assert pair.session.navdata is not None
    assert ArdroneState.COM_WATCHDOG not in pair.session.navdata.state


def test_two_seconds_without_navdata_is_link_down_and_the_session_stops() -> None:
    pair = make_pair()
    pair.connect()
    pair.navdata_up = False
    t0 = pair.now_s
    pair.run(3.0)
    down = [e for e in pair.events if isinstance(e, LinkDown)]
    assert len(down) == 1 and not down[0].during_connect
    assert 2.0 <= down[0].silence_s <= 2.0 + NAVDATA_PERIOD_S + 2 * STEP_S
    assert pair.session.phase is Phase.LOST
    last_at = pair.at_log[-1][0]
    assert last_at - t0 <= 2.0 + NAVDATA_PERIOD_S + 2 * STEP_S
    assert len(pair.wakes) > 2  # it tried to wake the stream again meanwhile
    with pytest.raises(CommandRejected):
        pair.session.takeoff(pair.now_s)


def test_the_drone_hovers_then_lands_when_the_driver_goes_silent() -> None:
    pair = make_pair()
    pair.connect()
    pair.session.takeoff(pair.now_s)
    pair.run(1.0)
    pair.session.set_command(Command(pitch=0.5), pair.now_s)
    pair.run(0.05)
    pair.session.close()
    pair.run(2.1)
    assert pair.aircraft.commands[-1] == Pcmd.hover()
    assert pair.aircraft.state is DroneState.HOVERING
    pair.run(2.5)
    assert pair.aircraft.state is DroneState.LANDED


def test_no_navdata_at_all_is_link_down_during_connect() -> None:
    pair = make_pair(connect_timeout_s=1.0)
    pair.navdata_up = False
    pair.run(1.2)
    down = [e for e in pair.events if isinstance(e, LinkDown)]
    assert len(down) == 1 and down[0].during_connect and not down[0].navdata_seen
    assert len(pair.wakes) >= 4


def test_a_drone_that_never_clears_its_ack_is_link_down_with_navdata_seen() -> None:
    pair = make_pair(handshake_timeout_s=1.0)
    pair.at_filter = lambda d: b"AT*CTRL" not in d
    pair.run(1.2)
    down = [e for e in pair.events if isinstance(e, LinkDown)]
    assert len(down) == 1 and down[0].during_connect and down[0].navdata_seen
    assert pair.session.phase is Phase.LOST


def test_the_session_is_ready_only_once_demo_navdata_reports_the_state() -> None:
    pair = make_pair(connect_timeout_s=2.0)
    pair.has_state = False
    pair.run(1.5)
    assert pair.peer.demo_mode  # configured...
    assert pair.session.phase is Phase.CONFIGURING  # ...but nothing to fly on yet
    pair.has_state = True
    pair.run(0.2)
    assert pair.session.ready
    assert [e for e in pair.events if isinstance(e, Connected)]


def test_take_off_before_the_handshake_is_rejected() -> None:
    pair = make_pair()
    pair.run(0.01)
    with pytest.raises(CommandRejected, match="connecting"):
        pair.session.takeoff(pair.now_s)


def test_emergency_cuts_the_motors_and_reset_recovers() -> None:
    pair = make_pair()
    pair.connect()
    pair.session.takeoff(pair.now_s)
    pair.run(1.0)
    pair.session.emergency(pair.now_s)
    pair.run(0.3)
    assert pair.session.state is DroneState.EMERGENCY
    with pytest.raises(CommandRejected, match="emergency"):
        pair.session.takeoff(pair.now_s)
    t0 = pair.now_s
    pair.run(0.3)
    refs = [c for c in pair.commands_between(t0, pair.now_s) if isinstance(c, Ref)]
    assert refs and not any(r.emergency for r in refs)  # the toggle ended
    pair.session.reset(pair.now_s)
    pair.run(0.3)
    assert pair.session.state is DroneState.LANDED
    pair.session.takeoff(pair.now_s)
    pair.run(1.0)
    assert pair.session.state is DroneState.HOVERING


def test_a_key_the_drone_never_acknowledges_is_reported_and_skipped() -> None:
    pair = make_pair(ack_timeout_s=0.1, config_retries=2)
    pair.at_filter = lambda d: b"control:outdoor" not in d
    pair.connect(within_s=2.5)
    failed = [e for e in pair.events if isinstance(e, ConfigFailed)]
    assert failed == [ConfigFailed("control:outdoor", "FALSE")]
    sent = [c for c in pair.commands_between(0, pair.now_s) if isinstance(c, Config)]
    assert sum(c.key == "control:outdoor" for c in sent) == 3
    assert pair.peer.config["video:video_codec"] == "129"


def test_reordered_and_malformed_navdata_are_dropped() -> None:
    pair = make_pair()
    pair.connect()
    peer, session = pair.peer, pair.session
    packet = peer.navdata(pair.aircraft.telemetry(pair.now_s), pair.now_s)
    old = peer.navdata(pair.aircraft.telemetry(pair.now_s), pair.now_s)
    session.receive_navdata(old, pair.now_s)
    session.receive_navdata(packet, pair.now_s)
    assert session.dropped_out_of_order == 1
    session.receive_navdata(b"\x01\x02\x03\x04", pair.now_s)
    assert session.bad_packets == 1


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.lists(st.binary(max_size=300), max_size=20))
def test_any_bytes_on_the_navdata_port_never_break_the_session(datagrams: list[bytes]) -> None:
    session = ArdroneSession(ArdroneConfig(), 0.0)
    for i, datagram in enumerate(datagrams):
        session.receive_navdata(datagram, i * 0.01)
        session.poll(i * 0.01)
    bad = [e for e in session.events() if isinstance(e, BadNavdata)]
    assert len(bad) == session.bad_packets <= len(datagrams)
    assert session.phase in (Phase.WAKING, Phase.CLEARING_ACK, Phase.CONFIGURING)


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.lists(st.binary(max_size=300), max_size=20))
def test_any_bytes_on_the_at_port_never_break_the_peer(datagrams: list[bytes]) -> None:
    peer = ArdronePeer(0.0)
    for i, datagram in enumerate(datagrams):
        peer.receive_at(datagram, i * 0.01)
        peer.poll(i * 0.01)
    assert parse_navdata(peer.navdata(None, 1.0)).sequence == 1


def test_flat_trim_on_the_ground_and_compass_calibration_in_flight() -> None:
    pair = make_pair()
    pair.connect()
    with pytest.raises(CommandRejected, match="in flight"):
        pair.session.calibrate_magnetometer(pair.now_s)
    t0 = pair.now_s
    pair.session.flat_trim(pair.now_s)
    pair.run(0.05)
    assert sum(isinstance(c, Ftrim) for c in pair.commands_between(t0, pair.now_s)) == 1
    pair.session.takeoff(pair.now_s)
    pair.run(1.0)
    with pytest.raises(CommandRejected, match="landed"):
        pair.session.flat_trim(pair.now_s)
    t1 = pair.now_s
    pair.session.calibrate_magnetometer(pair.now_s)
    pair.run(0.05)
    assert Calib(0) in pair.commands_between(t1, pair.now_s)


def refs_between(pair: Pair, start_s: float, end_s: float) -> list[Ref]:
    return [c for c in pair.commands_between(start_s, end_s) if isinstance(c, Ref)]


def test_a_new_session_keeps_a_drone_it_finds_flying_in_the_air_until_told_to_land() -> None:
    pair = make_pair()
    pair.connect()
    pair.session.takeoff(pair.now_s)
    pair.run(1.0)
    pair.session.set_command(Command(pitch=0.5), pair.now_s)
    pair.run(0.1)
    # The driver's process dies; a new one connects to the drone while it still flies.
    pair.session.close()
    pair.session = ArdroneSession(ArdroneConfig(), pair.now_s)
    t0 = pair.now_s
    pair.connect()
    refs = refs_between(pair, t0, pair.now_s)
    assert refs and all(r.takeoff for r in refs)  # nothing sent before the drone was heard
    assert pair.aircraft.state is DroneState.HOVERING
    assert pair.aircraft.commands[-1] == Pcmd.hover()  # the old command is not flown
    pair.session.land(pair.now_s)
    pair.run(1.0)
    assert pair.aircraft.state is DroneState.LANDED


def test_a_new_session_leaves_a_landed_drone_on_the_ground() -> None:
    pair = make_pair()
    pair.connect()
    pair.session.close()
    pair.session = ArdroneSession(ArdroneConfig(), pair.now_s)
    t0 = pair.now_s
    pair.connect()
    assert not any(r.takeoff for r in refs_between(pair, t0, pair.now_s))
    assert pair.aircraft.state is DroneState.LANDED


def test_a_drone_that_lands_on_its_own_is_not_sent_back_up_when_the_link_returns() -> None:
    pair = make_pair()
    pair.connect()
    pair.session.takeoff(pair.now_s)
    pair.run(1.0)
    pair.at_up = False  # the drone hears nothing: it hovers 2 s, then lands
    pair.run(5.0)
    assert pair.aircraft.state is DroneState.LANDED
    assert pair.session.state is DroneState.LANDED
    pair.at_up = True
    t0 = pair.now_s
    pair.run(1.0)
    refs = refs_between(pair, t0, pair.now_s)
    assert refs and not any(r.takeoff for r in refs)
    assert pair.aircraft.state is DroneState.LANDED


def test_the_handshake_finishes_through_a_link_that_loses_a_fifth_each_way() -> None:
    rng = random.Random(4)
    pair = make_pair()
    pair.at_filter = lambda _d: rng.random() >= 0.2
    receive = pair.session.receive_navdata

    def lossy(data: bytes, now_s: float) -> None:
        if rng.random() >= 0.2:
            receive(data, now_s)

    pair.session.receive_navdata = lossy  # type: ignore[method-assign]
    pair.run(10.0)
    assert pair.session.ready
    assert not any(isinstance(e, LinkDown) for e in pair.events)


def test_a_new_session_whose_first_datagram_is_lost_is_heard_at_once_after_a_long_flight() -> None:
    pair = make_pair()
    pair.connect()
    pair.session.takeoff(pair.now_s)
    pair.run(30.0)  # the drone's count is now in the thousands
    assert pair.aircraft.state is DroneState.HOVERING
    pair.session.close()
    pair.session = ArdroneSession(ArdroneConfig(), pair.now_s)
    lost: list[bytes] = []

    def lose_the_first(datagram: bytes) -> bool:
        if lost:
            return True
        lost.append(datagram)
        return False

    pair.at_filter = lose_the_first
    t0 = pair.now_s
    pair.connect(within_s=3.0)  # the lost datagram held the first CONFIG: resent
    starts = [parse_datagram(d)[0].seq for t, d in pair.at_log if t >= t0]
    assert lost and parse_datagram(lost[0])[0].seq == 1
    # Numbered from 1 until the drone acknowledged a CONFIG of ours, then onwards.
    again = len(list(itertools.takewhile(lambda seq: seq == 1, starts)))
    after = starts[again:]
    assert again >= 2 and len(after) > 10
    assert after == sorted(after) and len(set(after)) == len(after) and after[0] > 1
    pair.session.land(pair.now_s)
    pair.run(1.0)
    assert pair.aircraft.state is DroneState.LANDED
