"""The mode state machine: its table, stop and go, LOST and re-acquisition."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.command import AXES
from sketchpilot.control.modes import (
    TRANSITIONS,
    USER_EVENTS,
    Mode,
    ModeEvent,
    ModeRefused,
    ModeState,
)
from sketchpilot.errors import CommandRejected


def run(*events: ModeEvent, start: ModeState | None = None) -> ModeState:
    state = start if start is not None else ModeState()
    for event in events:
        state = state.on(event)
    return state


def test_selecting_a_target_enters_tracking() -> None:
    assert run(ModeEvent.SELECT).mode is Mode.TRACKING


def test_stop_leaves_every_autonomous_mode_at_once() -> None:
    for before in (Mode.TRACKING, Mode.ORBIT, Mode.LOST):
        state = ModeState(before, Mode.TRACKING if before is Mode.LOST else None)
        assert state.on(ModeEvent.STOP).mode is Mode.MANUAL


def test_go_resumes_the_mode_that_stop_left() -> None:
    assert run(ModeEvent.SELECT, ModeEvent.STOP, ModeEvent.GO).mode is Mode.TRACKING
    orbit = run(ModeEvent.SELECT, ModeEvent.ORBIT, ModeEvent.STOP)
    assert orbit == ModeState(Mode.MANUAL, Mode.ORBIT)
    assert orbit.on(ModeEvent.GO).mode is Mode.ORBIT


def test_go_with_nothing_to_resume_stays_manual() -> None:
    assert run(ModeEvent.GO) == ModeState()


def test_losing_the_target_enters_lost_and_reacquiring_returns_to_the_mode_it_was_in() -> None:
    lost = run(ModeEvent.SELECT, ModeEvent.ORBIT, ModeEvent.TARGET_LOST)
    assert lost == ModeState(Mode.LOST, Mode.ORBIT)
    assert lost.on(ModeEvent.REACQUIRED) == ModeState(Mode.ORBIT)
    tracking = run(ModeEvent.SELECT, ModeEvent.TARGET_LOST, ModeEvent.REACQUIRED)
    assert tracking == ModeState(Mode.TRACKING)


def test_lost_times_out_to_manual_with_nothing_to_resume() -> None:
    state = run(ModeEvent.SELECT, ModeEvent.TARGET_LOST, ModeEvent.LOST_TIMEOUT)
    assert state == ModeState()
    assert state.on(ModeEvent.GO) == ModeState()


def test_stop_while_lost_remembers_what_was_lost() -> None:
    state = run(ModeEvent.SELECT, ModeEvent.ORBIT, ModeEvent.TARGET_LOST, ModeEvent.STOP)
    assert state == ModeState(Mode.MANUAL, Mode.ORBIT)


def test_an_orbit_that_reaches_its_angle_returns_to_tracking() -> None:
    assert run(ModeEvent.SELECT, ModeEvent.ORBIT, ModeEvent.ORBIT_DONE).mode is Mode.TRACKING


def test_release_forgets_the_target_from_any_mode() -> None:
    for mode in Mode:
        resume = Mode.TRACKING if mode is not Mode.MANUAL else None
        assert ModeState(mode, resume).on(ModeEvent.RELEASE) == ModeState()


def test_an_orbit_without_a_target_is_refused_with_a_message() -> None:
    with pytest.raises(ModeRefused, match="draw a box"):
        run(ModeEvent.ORBIT)
    assert issubclass(ModeRefused, CommandRejected)


def test_system_events_that_do_not_apply_are_ignored() -> None:
    for event in (
        ModeEvent.TARGET_LOST,
        ModeEvent.REACQUIRED,
        ModeEvent.LOST_TIMEOUT,
        ModeEvent.ORBIT_DONE,
    ):
        assert ModeState().on(event) == ModeState()
    assert ModeState(Mode.TRACKING).on(ModeEvent.ORBIT_DONE) == ModeState(Mode.TRACKING)


def test_every_user_request_is_defined_or_refused_in_every_mode() -> None:
    for mode in Mode:
        state = ModeState(mode, Mode.TRACKING if mode is Mode.LOST else None)
        for event in USER_EVENTS:
            if (mode, event) in TRANSITIONS:
                assert isinstance(state.on(event), ModeState)
            else:
                with pytest.raises(ModeRefused):
                    state.on(event)


def test_only_tracking_and_orbit_collect_images() -> None:
    assert {m for m in Mode if m.collecting} == {Mode.TRACKING, Mode.ORBIT}


def test_tracking_leaves_translation_to_the_pilot_and_orbit_leaves_nothing() -> None:
    assert Mode.MANUAL.pilot_axes == frozenset(AXES)
    assert Mode.TRACKING.pilot_axes == frozenset({"roll", "pitch"})
    assert Mode.ORBIT.pilot_axes == frozenset()


def test_a_resume_mode_other_than_tracking_or_orbit_is_refused() -> None:
    with pytest.raises(ValueError):
        ModeState(Mode.MANUAL, Mode.LOST)


@given(st.lists(st.sampled_from(list(ModeEvent)), max_size=40))
def test_any_sequence_of_events_keeps_a_valid_state_and_stop_always_ends_in_manual(
    events: list[ModeEvent],
) -> None:
    state = ModeState()
    for event in events:
        try:
            state = state.on(event)
        except ModeRefused:
            assert event in USER_EVENTS
        assert state.resume in (None, Mode.TRACKING, Mode.ORBIT)
        if state.mode is Mode.LOST:
            assert state.resume is not None  # LOST always knows what it lost
    assert state.on(ModeEvent.STOP).mode is Mode.MANUAL
