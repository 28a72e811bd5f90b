"""The arbiter: priorities, the pilot lease, the dead man and the merge by axis."""

from __future__ import annotations

import pytest

from sketchpilot.command import Command, PartialCommand
from sketchpilot.control.arbiter import Arbiter, ArbiterParams, PilotBusy, StrokeClosed
from sketchpilot.sketch import Pad

FORWARD = Command(pitch=0.4)
CLIMB = Command(vz=0.3)


def test_nobody_commanding_means_hover() -> None:
    assert Arbiter().command(0.0).is_hover


def test_a_stroke_flies_until_the_dead_man_expires_it() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    assert arbiter.command(0.29) == FORWARD
    assert arbiter.command(0.31).is_hover


def test_refreshing_a_stroke_keeps_it_alive() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    for k in range(1, 20):
        arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.1 * k, start=False)
    assert arbiter.command(2.0) == FORWARD


def test_ending_a_stroke_hovers_at_once() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    arbiter.end_stroke("a", Pad.TRANSLATE, 0.05)
    assert arbiter.command(0.06).is_hover


def test_two_pads_merge_by_axis_and_ignore_foreign_axes() -> None:
    arbiter = Arbiter()
    # A translate stroke carrying a stray vz must not set vz: only the pad's own axes count.
    arbiter.stroke("a", Pad.TRANSLATE, Command(pitch=0.4, vz=0.9), 0.0, start=True)
    arbiter.stroke("a", Pad.ALTITUDE, CLIMB, 0.0, start=True)
    assert arbiter.command(0.1) == Command(pitch=0.4, vz=0.3)


def test_second_client_is_refused_while_the_first_pilots() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    with pytest.raises(PilotBusy) as refused:
        arbiter.stroke("b", Pad.YAW, Command(yaw_rate=0.5), 0.2, start=True)
    assert refused.value.pilot_id == "a"
    assert arbiter.command(0.2) == FORWARD


def test_lease_ends_one_second_after_the_last_stroke() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    arbiter.end_stroke("a", Pad.TRANSLATE, 0.5)
    assert arbiter.pilot(1.49) == "a"
    with pytest.raises(PilotBusy):
        arbiter.stroke("b", Pad.TRANSLATE, FORWARD, 1.49, start=True)
    assert arbiter.pilot(1.5) is None
    arbiter.stroke("b", Pad.TRANSLATE, FORWARD, 1.5, start=True)
    assert arbiter.pilot(1.5) == "b"


def test_a_departing_pilot_frees_the_pads_and_hovers() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    arbiter.drop_client("a")
    assert arbiter.pilot(0.01) is None
    assert arbiter.command(0.01).is_hover


def test_autopilot_fills_axes_the_pilot_does_not_hold() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    auto = PartialCommand(pitch=-0.2, vz=0.1, yaw_rate=0.3)
    assert arbiter.command(0.1, auto) == Command(pitch=0.4, vz=0.1, yaw_rate=0.3)


def test_pilot_strokes_on_axes_the_mode_keeps_are_ignored() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.YAW, Command(yaw_rate=-0.5), 0.0, start=True)
    arbiter.stroke("a", Pad.TRANSLATE, Command(roll=0.3), 0.0, start=True)
    auto = PartialCommand(vz=0.0, yaw_rate=0.2)
    got = arbiter.command(0.1, auto, pilot_axes=frozenset({"roll", "pitch"}))
    assert got == Command(roll=0.3, yaw_rate=0.2)


def test_stop_wins_over_held_strokes_and_the_autopilot_until_go() -> None:
    arbiter = Arbiter()
    auto = PartialCommand(yaw_rate=0.3)
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    arbiter.stop()
    assert arbiter.command(0.05, auto).is_hover
    # The finger that was down through the stop stays dead: its moves are refused.
    with pytest.raises(StrokeClosed, match="start a new stroke"):
        arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.1, start=False)
    assert arbiter.command(0.1, auto).is_hover
    # A new stroke flies; the autopilot waits for go.
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.2, start=True)
    assert arbiter.command(0.2, auto) == FORWARD
    arbiter.go()
    assert arbiter.command(0.25, auto) == Command(pitch=0.4, yaw_rate=0.3)


def test_only_a_start_opens_a_stroke() -> None:
    arbiter = Arbiter()
    with pytest.raises(StrokeClosed, match="only a start opens one"):
        arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=False)
    # A refused move takes no lease and flies nothing.
    assert arbiter.pilot(0.0) is None and arbiter.command(0.0).is_hover
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.1, start=True)
    arbiter.end_stroke("a", Pad.TRANSLATE, 0.2)
    with pytest.raises(StrokeClosed, match="start a new stroke"):
        arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.25, start=False)
    assert arbiter.command(0.25).is_hover


def test_an_expired_stroke_stays_dead_when_its_moves_come_back() -> None:
    arbiter = Arbiter()
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 0.0, start=True)
    # A frozen page: no refresh for 2 s, then its moves resume (no tick in between).
    for t in (0.31, 2.0, 2.1):
        with pytest.raises(StrokeClosed):
            arbiter.stroke("a", Pad.TRANSLATE, FORWARD, t, start=False)
        assert arbiter.command(t).is_hover
    arbiter.stroke("a", Pad.TRANSLATE, FORWARD, 2.2, start=True)
    assert arbiter.command(2.2) == FORWARD


def test_a_stick_stopped_or_expired_stays_dead_until_centred_even_after_the_lease() -> None:
    arbiter = Arbiter()
    arbiter.stick("a", Pad.TRANSLATE, FORWARD, 0.0)
    assert arbiter.command(0.0) == FORWARD
    arbiter.stop()
    for t in (0.1, 1.5, 3.0):  # the lease ran out meanwhile
        with pytest.raises(StrokeClosed, match="centre it"):
            arbiter.stick("a", Pad.TRANSLATE, FORWARD, t)
        assert arbiter.command(t).is_hover
    arbiter.end_stroke("a", Pad.TRANSLATE, 3.1)
    arbiter.stick("a", Pad.TRANSLATE, FORWARD, 3.2)
    assert arbiter.command(3.2) == FORWARD
    assert arbiter.command(3.6).is_hover  # the dead man
    with pytest.raises(StrokeClosed):
        arbiter.stick("a", Pad.TRANSLATE, FORWARD, 3.7)


def test_bad_timing_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="dead_man_s"):
        ArbiterParams(dead_man_s=0.0)
    with pytest.raises(ValueError, match="lease_s"):
        ArbiterParams(lease_s=float("nan"))
