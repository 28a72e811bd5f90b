"""The Tello session's flight phases, stepped on simulated time against the emulator's
`TelloPeer` over a perfect, a lossy and a blacked-out link (`tello_air.Air`)."""

from __future__ import annotations

import pytest
from tello_air import CLIMB_S, WIFI, Air

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.tello.commands import Verb
from sketchpilot.drone.tello.events import LinkDown, PhaseChanged, StateReceived
from sketchpilot.drone.tello.phases import FlightPhases, Unanswered
from sketchpilot.drone.tello.session import SessionPhase, TelloSession
from sketchpilot.drone.tello.state import TelloState
from sketchpilot.errors import CommandRejected, CommandTimeout, LinkLost
from sketchpilot.netfault import CLEAN, FaultProfile
from sketchpilot.sim.emulate.tello.peer import Ask


def test_take_off_fly_hover_and_land_move_the_phase_with_the_drones_answers() -> None:
    air = Air()
    air.connect()
    assert air.session.flight_phase is DroneState.LANDED
    air.session.takeoff(air.now_s)
    assert air.session.flight_phase is DroneState.TAKING_OFF
    assert air.session.fly((0, 50, 0, 0), air.now_s) is False  # no sticks while taking off
    air.run(CLIMB_S - 0.2)
    assert air.session.flight_phase is DroneState.TAKING_OFF and air.phase.airborne
    air.run(0.4)
    assert air.session.flight_phase is DroneState.HOVERING
    with pytest.raises(CommandRejected, match="hovering"):
        air.session.takeoff(air.now_s)
    assert air.session.fly((0, 50, 0, 0), air.now_s)
    air.run(0.05)
    assert air.session.flight_phase is DroneState.FLYING
    assert air.peer.rc == Command(pitch=0.5)
    assert air.session.fly((0, 0, 0, 0), air.now_s)
    assert air.session.flight_phase is DroneState.HOVERING
    air.session.land(air.now_s)
    assert air.session.flight_phase is DroneState.LANDING
    air.run(CLIMB_S + 0.2)
    assert air.session.flight_phase is DroneState.LANDED and air.phase is DroneState.LANDED
    assert air.changes() == [DroneState.HOVERING, DroneState.LANDED]
    assert air.session.land(air.now_s) is None  # on the ground: nothing to land
    assert air.asks == [Ask.TAKEOFF, Ask.LAND]


def test_a_lost_take_off_or_landing_reply_is_made_good_by_the_heights() -> None:
    air = Air()
    air.connect()
    air.drop_replies = True  # no ok will come
    sent_s = air.now_s
    air.session.takeoff(air.now_s)
    air.run(CLIMB_S + 0.5)
    assert air.session.flight_phase is DroneState.TAKING_OFF and air.phase.airborne
    # At its next send time (a third of its 20 s deadline) the heights say it is up;
    # sending it again would be answered error, and waiting on would hold back the
    # keep-alive until the drone lands by itself.
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, 5)
    assert air.now_s - sent_s == pytest.approx(20.0 / 3, abs=0.05)
    air.drop_replies = False  # the keep-alive that follows is answered
    air.until(lambda: not air.session.busy, 3)
    air.drop_replies = True
    air.session.land(air.now_s)
    air.until(lambda: air.session.flight_phase is DroneState.LANDED, 8)
    air.run(20.0)
    assert air.changes() == [DroneState.HOVERING, DroneState.LANDED]
    assert air.asks == [Ask.TAKEOFF, Ask.LAND] and air.peer.auto_landings == 0


def test_a_lost_take_off_or_landing_is_sent_again() -> None:
    air = Air()
    air.connect()
    air.up_model.set_profile(FaultProfile(loss=1.0))
    air.session.takeoff(air.now_s)
    air.run(1.0)
    air.up_model.set_profile(CLEAN)
    air.until(lambda: air.asks == [Ask.TAKEOFF], 7)
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, CLIMB_S + 0.5)
    air.up_model.set_profile(FaultProfile(loss=1.0))
    air.session.land(air.now_s)
    air.run(0.5)
    air.up_model.set_profile(CLEAN)
    air.until(lambda: air.session.flight_phase is DroneState.LANDED, 7 / 3 + CLIMB_S + 0.5)
    assert air.asks == [Ask.TAKEOFF, Ask.LAND]
    assert air.changes() == [DroneState.HOVERING, DroneState.LANDED]


def test_a_failed_take_off_is_landed_again_with_its_reason() -> None:
    air = Air(up=FaultProfile(loss=0.0))
    air.connect()
    air.up_model.set_profile(FaultProfile(loss=1.0))
    air.down_model.set_profile(FaultProfile(loss=1.0))
    air.session.takeoff(air.now_s)
    air.run(2.5)  # link lost at 2 s: the take-off fails with it
    changes = [e for e in air.events if isinstance(e, PhaseChanged)]
    assert [c.phase for c in changes] == [DroneState.LANDED]
    assert isinstance(changes[0].error, LinkLost)


def test_an_auto_landing_is_seen_in_the_heights() -> None:
    air = Air()
    air.connect()
    air.session.takeoff(air.now_s)
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, 5)
    air.session.datagrams_to_send = lambda: []  # type: ignore[method-assign]
    air.run(15.0 + CLIMB_S + 0.5)  # the peer's 15 s without commands, then its descent
    assert air.peer.auto_landings == 1 and air.phase is DroneState.LANDED
    assert air.session.flight_phase is DroneState.LANDED


def test_a_new_session_finds_a_flying_drone_flying_and_can_land_it() -> None:
    """A restarted ground station: the drone is still up (its auto-land is 15 s)."""
    air = Air()
    air.connect()
    air.session.takeoff(air.now_s)
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, 5)
    air.session = TelloSession()  # the old one died with its process
    air.run(3.0)
    air.connect()  # the state flows again meanwhile: three samples say it is up
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, 1.0)
    assert [c for c in air.changes() if c is not DroneState.HOVERING] == []
    assert air.session.land(air.now_s) is not None
    air.until(lambda: air.session.flight_phase is DroneState.LANDED, CLIMB_S + 1)
    assert air.phase is DroneState.LANDED and air.peer.auto_landings == 0


def test_an_emergency_cuts_the_phase_until_a_reset() -> None:
    air = Air()
    air.connect()
    air.session.takeoff(air.now_s)
    air.run(0.5)
    air.session.emergency(air.now_s)
    assert air.session.flight_phase is DroneState.EMERGENCY
    air.run(CLIMB_S)
    assert air.session.flight_phase is DroneState.EMERGENCY
    assert air.session.land(air.now_s) is None  # the motors are off already
    air.session.reset()
    assert air.session.flight_phase is DroneState.LANDED
    air.session.takeoff(air.now_s)
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, CLIMB_S + 1)
    assert air.asks[-1] is Ask.RESET_AND_TAKEOFF


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_through_20_percent_loss_and_40_ms_delay_a_whole_flight_works(seed: int) -> None:
    air = Air(WIFI, WIFI, seed)
    air.connect()
    air.session.takeoff(air.now_s)
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, 25)
    assert air.phase is DroneState.HOVERING
    for _ in range(100):  # 1 s forward at 10 Hz, as the control loop sends
        air.session.fly((0, 40, 0, 0), air.now_s)
        air.run(0.1)
    assert air.peer.rc == Command(pitch=0.4)
    air.session.fly((0, 0, 0, 0), air.now_s)
    air.run(1.0)
    assert air.peer.rc == Command.hover()
    assert air.session.land(air.now_s) is not None
    air.until(lambda: air.session.flight_phase is DroneState.LANDED, 25)
    assert air.phase is DroneState.LANDED
    assert air.up_model.counts.dropped > 0 and air.down_model.counts.dropped > 0


def test_after_a_blackout_the_session_reconnects_keeps_the_phase_and_flies_nothing_stale() -> None:
    air = Air(WIFI, WIFI, seed=4)
    air.connect()
    air.session.takeoff(air.now_s)
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, 25)
    air.session.fly((0, 40, 0, 0), air.now_s)
    air.run(0.3)
    air.session.fly((0, 0, 0, 0), air.now_s)
    air.run(0.3)
    air.blackout.start(air.now_s, 3.0)
    dark_s = air.now_s
    air.session.fly((0, 60, 0, 0), air.now_s)  # sent into the dark, and expires
    air.until(lambda: any(isinstance(e, LinkDown) for e in air.events), 3.0)
    assert air.now_s - dark_s == pytest.approx(2.0, abs=0.2)
    assert air.session.phase is SessionPhase.LOST
    assert air.session.flight_phase is DroneState.HOVERING  # kept while nothing is known
    assert air.session.fly((0, 60, 0, 0), air.now_s) is False
    reconnect(air)  # as the driver does
    assert air.now_s - dark_s > 3.0
    air.run(1.0)
    assert air.peer.rc == Command(pitch=0.0)  # the forward sent into the dark is not flown
    assert air.phase is DroneState.HOVERING and air.session.flight_phase is DroneState.HOVERING
    assert air.peer.auto_landings == 0  # 3 s is well under the Tello's 15 s
    states = [e for e in air.events if isinstance(e, StateReceived) and e.time_s > dark_s + 3]
    assert states and all(s.phase is DroneState.HOVERING for s in states)


def test_the_heights_need_three_samples_in_a_row() -> None:
    phases = FlightPhases(DroneState.HOVERING)
    ground = TelloState(0.0, 0.0, 0.0, 0.0, 80.0, tof_m=0.1)
    air = TelloState(0.0, 0.0, 0.0, 1.0, 80.0, tof_m=1.1)
    assert phases.on_state(ground) is None and phases.on_state(ground) is None
    assert phases.on_state(air) is None  # a glitch resets the count
    assert phases.on_state(ground) is None and phases.on_state(ground) is None
    change = phases.on_state(ground)
    assert change is not None and change.phase is DroneState.LANDED
    assert [phases.on_state(air) for _ in range(2)] == [None, None]
    back = phases.on_state(air)
    assert back is not None and back.phase is DroneState.HOVERING
    # A take-off timeout after the heights moved the phase on changes nothing.
    assert phases.on_outcome(Verb.TAKEOFF, CommandTimeout("takeoff", 20.0)) is None


def test_an_unanswered_landing_is_waited_on_while_the_drone_comes_down() -> None:
    phases = FlightPhases(DroneState.HOVERING)
    for height_m in (1.0, 1.0, 1.0):
        phases.on_state(TelloState(0.0, 0.0, 0.0, height_m, 80.0, tof_m=height_m + 0.1))
    assert phases.unanswered(Verb.TAKEOFF, 0.0) is Unanswered.DONE
    assert phases.unanswered(Verb.LAND, 1.0) is Unanswered.LOST  # not lower: lost
    phases.on_state(TelloState(0.0, 0.0, 0.0, 0.6, 80.0, tof_m=0.7))
    assert phases.unanswered(Verb.LAND, 1.0) is Unanswered.WAIT  # coming down
    for _ in range(3):
        phases.on_state(TelloState(0.0, 0.0, 0.0, 0.0, 80.0, tof_m=0.1))
    assert phases.unanswered(Verb.LAND, 1.0) is Unanswered.DONE
    assert phases.unanswered(Verb.TAKEOFF, 0.0) is Unanswered.LOST


def reconnect(air: Air) -> None:
    """What the driver does after a loss: `command` until it is answered."""
    while air.session.phase is not SessionPhase.CONNECTED:
        if air.session.phase in (SessionPhase.IDLE, SessionPhase.LOST):
            air.session.connect(air.now_s)
        air.run(0.05)


@pytest.mark.parametrize("button", ["land", "emergency"])
def test_a_land_or_emergency_pressed_while_the_link_is_down_goes_first_when_it_is_back(
    button: str,
) -> None:
    air = Air()
    air.connect()
    air.session.takeoff(air.now_s)
    air.until(lambda: air.session.flight_phase is DroneState.HOVERING, 5)
    air.blackout.start(air.now_s, 3.0)
    air.until(lambda: air.session.phase is SessionPhase.LOST, 3)
    if button == "land":
        assert air.session.land(air.now_s) is None  # nothing to send it to: owed
        assert air.session.flight_phase is DroneState.LANDING
    else:
        air.session.emergency(air.now_s)  # sent into the dark, and owed
        assert air.session.flight_phase is DroneState.EMERGENCY
    air.run(0.5)
    assert air.phase is DroneState.HOVERING  # the drone heard nothing
    reconnect(air)
    air.run(CLIMB_S + 0.5)
    if button == "land":
        assert air.asks == [Ask.TAKEOFF, Ask.LAND] and air.phase is DroneState.LANDED
        assert air.session.flight_phase is DroneState.LANDED
    else:
        assert air.asks == [Ask.TAKEOFF, Ask.EMERGENCY] and air.phase is DroneState.EMERGENCY
    air.run(5.0)
    assert len(air.asks) == 2  # owed once, not again
