"""The driver's `TelloSession` against the emulator's `TelloPeer`, joined by a perfect
link on simulated time (`tello_air.Air`): the two sans-I/O halves of the Tello SDK
speak to each other."""

from __future__ import annotations

from tello_air import CLIMB_S, Air
from tello_outcomes import outcome

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello.commands import TelloCommandError
from sketchpilot.drone.tello.session import (
    CommandDone,
    CommandFailed,
    SessionPhase,
    StateReceived,
)
from sketchpilot.sim.emulate.tello.config import TelloEmulatorConfig
from sketchpilot.sim.emulate.tello.peer import Ask, PeerOutput, TelloPeer


def connected() -> Air:
    pair = Air()
    pair.session.connect(pair.now_s)
    pair.step()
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
    pair.run(CLIMB_S - 0.1)
    answered = [e for e in pair.events if isinstance(e, CommandDone) and e.request_id == takeoff]
    assert pair.peer.busy and answered == []
    pair.run(0.2)
    assert (
        isinstance(outcome(pair.events, takeoff), CommandDone) and pair.phase is DroneState.HOVERING
    )
    land = pair.request(cmds.land())
    pair.run(CLIMB_S + 0.1)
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
    pair.run(CLIMB_S + 0.1)
    # rc a b c d: a right, b forward, c up, d clockwise; Command is FLU.
    pair.session.rc(50, 25, -100, 10, pair.now_s)
    pair.step()
    assert pair.peer.rc == Command(roll=-0.5, pitch=0.25, vz=-1.0, yaw_rate=-0.1)


def test_an_emergency_during_the_take_off_cuts_the_motors_and_cancels_it() -> None:
    pair = connected()
    takeoff = pair.request(cmds.takeoff())
    pair.run(0.5)
    pair.events += pair.session.emergency(pair.now_s)
    pair.step()
    assert pair.asks == [Ask.TAKEOFF, Ask.CANCEL, Ask.EMERGENCY]
    assert pair.phase is DroneState.EMERGENCY and not pair.peer.busy
    assert isinstance(outcome(pair.events, takeoff), CommandFailed)
    # A Tello takes off again after an emergency: from its start pad.
    pair.run(1.0)
    again = pair.request(cmds.takeoff())
    pair.run(CLIMB_S + 0.1)
    assert (
        isinstance(outcome(pair.events, again), CommandDone)
        and pair.asks[-1] is Ask.RESET_AND_TAKEOFF
    )


def test_the_sessions_keepalive_stops_the_peers_auto_landing_and_silence_does_not() -> None:
    pair = connected()
    pair.request(cmds.takeoff())
    pair.run(CLIMB_S + 0.1)
    pair.run(40.0)  # hovering, nothing asked: the session sends battery? every 5 s
    assert pair.peer.auto_landings == 0 and pair.phase is DroneState.HOVERING
    silent = connected()
    silent.request(cmds.takeoff())
    silent.run(CLIMB_S + 0.1)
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
