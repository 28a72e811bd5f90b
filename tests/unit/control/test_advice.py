"""What the page is told about the flight: the texts say what the drone does, on the
ground as in the air."""

from __future__ import annotations

from sketchpilot.control.advice import MODE_TEXT, flight_warnings
from sketchpilot.control.holds import Holds
from sketchpilot.control.modes import Mode


def warnings(mode: Mode, *, grounded: bool, search_left_s: float | None = None) -> list[str]:
    return flight_warnings(
        mode,
        lost_timeout_s=3.0,
        search_left_s=search_left_s,
        autopilot_warning=None,
        holds=[],
        collection_failure=None,
        collecting=True,
        grounded=grounded,
    )


def test_a_target_lost_on_the_ground_is_not_said_to_be_hovered_over() -> None:
    air = warnings(Mode.LOST, grounded=False)
    ground = warnings(Mode.LOST, grounded=True)
    assert air[0] == "Target lost: hovering and searching for it (3 s before manual flight)."
    assert ground[0] == "Target lost: searching for it (3 s before manual flight)."
    assert "Collection paused while the target is lost." in ground
    orbit = warnings(Mode.LOST, grounded=False, search_left_s=7.4)
    assert orbit[0].startswith("Target lost during the orbit") and "(7 s left" in orbit[0]
    # The mode change's own text is told on the ground as in the air.
    assert MODE_TEXT[Mode.LOST].startswith("Target lost") and "hover" not in MODE_TEXT[Mode.LOST]


def test_a_stop_on_the_ground_says_take_off_not_go() -> None:
    holds = Holds(max_backoff_s=2.0, stopped=True)
    holds.airborne = True
    assert holds.warnings(False, True, 0.0) == ["Stopped: press Go to track the target again."]
    holds.airborne = False
    assert holds.warnings(False, True, 0.0) == [
        "On the ground: take off to track the target again."
    ]
    assert holds.warnings(False, False, 0.0) == []  # nothing to resume: nothing said
