"""The driver's `TelloSession` against the emulator's `TelloPeer`, joined by a perfect
link on simulated time: the two sans-I/O halves of the Tello SDK speak to each other."""

from __future__ import annotations

from dataclasses import dataclass, field

from tello_outcomes import outcome

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello.commands import TelloCommandError
from sketchpilot.drone.tello.session import (
    CommandDone,
    CommandFailed,
    Event,
    SessionPhase,
    StateReceived,
    TelloSession,
)
from sketchpilot.geometry import Pose
from sketchpilot.sim.emulate.tello.config import TelloEmulatorConfig
from sketchpilot.sim.emulate.tello.peer import Ask, PeerOutput, TelloPeer
from sketchpilot.sim.truth import GroundTruth

TAKEOFF_S = 2.0  # how long the fake drone takes to climb (or to land)


@dataclass
class Pair:
    """The session, the peer, and a drone that climbs and lands in TAKEOFF_S."""

    session: TelloSession = field(default_factory=TelloSession)
    peer: TelloPeer = field(default_factory=lambda: TelloPeer(TelloEmulatorConfig(), 0.0))
    now_s: float = 0.0
    phase: DroneState = DroneState.LANDED
    events: list[Event] = field(default_factory=list)
    asks: list[Ask] = field(default_factory=list)
    # The long command the drone is doing, and when it is done.
    doing: tuple[Ask, float] | None = None
    _next_state_s: float = 0.0

    def telemetry(self) -> Telemetry:
        return Telemetry(self.now_s, self.phase, 87.0, 1.0 if self.phase.airborne else 0.0)

    def truth(self) -> GroundTruth:
        z_m = 1.0 if self.phase.airborne else 0.0
        return GroundTruth(0, self.now_s, Pose(0.0, 0.0, z_m, 0.0), ())

    def deliver(self) -> None:
        for datagram in self.session.datagrams_to_send():
            out = self.peer.on_datagram(
                datagram, self.phase, self.telemetry(), self.truth(), self.now_s
            )
            self.act(out)
            if out.reply is not None:
                self.reply(out.reply)

    def reply(self, text: str) -> None:
        self.events += self.session.on_reply(text.encode("ascii"), self.now_s)
        self.deliver()

    def act(self, out: PeerOutput) -> None:
        for ask in out.asks:
            self.asks.append(ask)
            if ask in (Ask.TAKEOFF, Ask.RESET_AND_TAKEOFF):
                self.phase = DroneState.TAKING_OFF
                self.doing = (ask, self.now_s + TAKEOFF_S)
            elif ask in (Ask.LAND, Ask.AUTO_LAND):
                self.phase = DroneState.LANDING
                self.doing = (ask, self.now_s + TAKEOFF_S)
            elif ask is Ask.EMERGENCY:
                self.phase, self.doing = DroneState.EMERGENCY, None
            elif ask is Ask.CANCEL:
                self.doing = None

    def run(self, duration_s: float, tick_s: float = 0.01) -> None:
        end_s = self.now_s + duration_s
        while self.now_s < end_s - 1e-9:
            self.now_s = round(self.now_s + tick_s, 9)
            if self.doing is not None and self.now_s >= self.doing[1]:
                ask, _ = self.doing
                self.doing = None
                up = ask in (Ask.TAKEOFF, Ask.RESET_AND_TAKEOFF)
                self.phase = DroneState.HOVERING if up else DroneState.LANDED
                if ask is not Ask.AUTO_LAND:
                    self.reply(self.peer.finished(True, self.now_s))
            if self.peer.sdk_mode and self.now_s >= self._next_state_s:
                self._next_state_s = self.now_s + 0.1
                self.act(self.peer.tick(self.phase, self.now_s))
                state = self.peer.state_datagram(self.telemetry(), self.truth())
                self.events += self.session.on_state(state, self.now_s)
            deadline = self.session.next_deadline_s()
            if deadline is not None and deadline <= self.now_s + 1e-9:
                self.events += self.session.on_timer(self.now_s)
            self.deliver()

    def request(self, command: cmds.TelloCommand) -> int:
        request_id = self.session.request(command, self.now_s)
        self.deliver()
        return request_id


def connected() -> Pair:
    pair = Pair()
    pair.session.connect(pair.now_s)
    pair.deliver()
    assert pair.session.phase is SessionPhase.CONNECTED and pair.peer.sdk_mode
    return pair


def test_the_session_connects_and_reads_the_peers_state_and_battery() -> None:
    pair = connected()
    pair.run(1.0)
    states = [e for e in pair.events if isinstance(e, StateReceived)]
    assert len(states) >= 9 and states[-1].state.battery_pct == 87.0
    battery = pair.request(cmds.battery())
    done = outcome(pair.events, battery)
    assert isinstance(done, CommandDone) and cmds.parse_battery_pct(done.reply) == 87.0


def test_take_off_and_land_are_answered_once_the_drone_is_there() -> None:
    pair = connected()
    takeoff = pair.request(cmds.takeoff())
    pair.run(TAKEOFF_S - 0.1)
    answered = [e for e in pair.events if isinstance(e, CommandDone) and e.request_id == takeoff]
    assert pair.peer.busy and answered == []
    pair.run(0.2)
    assert (
        isinstance(outcome(pair.events, takeoff), CommandDone) and pair.phase is DroneState.HOVERING
    )
    land = pair.request(cmds.land())
    pair.run(TAKEOFF_S + 0.1)
    assert isinstance(outcome(pair.events, land), CommandDone) and pair.phase is DroneState.LANDED
    assert pair.asks == [Ask.TAKEOFF, Ask.LAND]


def test_a_land_on_the_ground_is_refused_as_a_tello_refuses_it() -> None:
    pair = connected()
    land = pair.request(cmds.land())
    pair.run(0.1)
    failed = outcome(pair.events, land)
    assert isinstance(failed, CommandFailed) and isinstance(failed.error, TelloCommandError)
    assert pair.asks == []


def test_the_sticks_reach_the_peer_with_the_sdks_signs() -> None:
    pair = connected()
    pair.request(cmds.takeoff())
    pair.run(TAKEOFF_S + 0.1)
    # rc a b c d: a right, b forward, c up, d clockwise; Command is FLU.
    pair.session.rc(50, 25, -100, 10, pair.now_s)
    pair.deliver()
    assert pair.peer.rc == Command(roll=-0.5, pitch=0.25, vz=-1.0, yaw_rate=-0.1)


def test_an_emergency_during_the_take_off_cuts_the_motors_and_cancels_it() -> None:
    pair = connected()
    takeoff = pair.request(cmds.takeoff())
    pair.run(0.5)
    pair.events += pair.session.emergency(pair.now_s)
    pair.deliver()
    assert pair.asks == [Ask.TAKEOFF, Ask.CANCEL, Ask.EMERGENCY]
    assert pair.phase is DroneState.EMERGENCY and not pair.peer.busy
    assert isinstance(outcome(pair.events, takeoff), CommandFailed)
    # A Tello takes off again after an emergency: from its start pad.
    pair.run(1.0)
    again = pair.request(cmds.takeoff())
    pair.run(TAKEOFF_S + 0.1)
    assert (
        isinstance(outcome(pair.events, again), CommandDone)
        and pair.asks[-1] is Ask.RESET_AND_TAKEOFF
    )


def test_the_sessions_keepalive_stops_the_peers_auto_landing_and_silence_does_not() -> None:
    pair = connected()
    pair.request(cmds.takeoff())
    pair.run(TAKEOFF_S + 0.1)
    pair.run(40.0)  # hovering, nothing asked: the session sends battery? every 5 s
    assert pair.peer.auto_landings == 0 and pair.phase is DroneState.HOVERING
    silent = connected()
    silent.request(cmds.takeoff())
    silent.run(TAKEOFF_S + 0.1)
    silent.session.datagrams_to_send = lambda: []  # type: ignore[method-assign]
    silent.run(16.0)
    assert silent.peer.auto_landings == 1 and Ask.AUTO_LAND in silent.asks


def test_nothing_but_command_is_obeyed_before_command() -> None:
    peer = TelloPeer(TelloEmulatorConfig(), 0.0)
    out = peer.on_datagram(b"takeoff", DroneState.LANDED, None, None, 0.0)
    assert out == PeerOutput("error") and not peer.sdk_mode
    assert peer.on_datagram(b"\xff\xfe", DroneState.LANDED, None, None, 0.0).heard is False
    assert peer.on_datagram(b"command", DroneState.LANDED, None, None, 0.0).reply == "ok"
    assert peer.on_datagram(b"flip l", DroneState.HOVERING, None, None, 0.0).reply == (
        "error Not supported"
    )
    assert peer.on_datagram(b"dance", DroneState.HOVERING, None, None, 0.0).reply == (
        "unknown command: dance"
    )
