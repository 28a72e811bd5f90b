"""What the page tells the pilot about the flight: the warnings of the state message and
the text of each mode change.

Pure: `flight_warnings` is given the facts (the mode, the orbit's search, the
autopilot's own warning, the holds, the collection) and returns the texts, in the order
the page shows them.
"""

from __future__ import annotations

from sketchpilot.control.modes import Mode

MODE_TEXT = {
    Mode.MANUAL: "Manual flight.",
    Mode.TRACKING: "Tracking the target: yaw and altitude follow it.",
    Mode.ORBIT: "Orbit: framing the target, then circling it.",
    Mode.LOST: "Target lost: hovering and searching for it.",
}


def flight_warnings(
    mode: Mode,
    *,
    lost_timeout_s: float,
    search_left_s: float | None,
    autopilot_warning: str | None,
    holds: list[str],
    collection_failure: str | None,
    collecting: bool,
) -> list[str]:
    """The flight's warnings now.

    search_left_s: while an orbit searches for its lost target, the seconds left (None:
    no orbit search). autopilot_warning: the newest decision's (too close, say). holds:
    the holds' own warnings (`Holds.warnings`). collection_failure: why the collection
    stopped, if it failed.
    """
    warnings: list[str] = []
    if mode is Mode.LOST:
        if search_left_s is not None:
            warnings.append(
                "Target lost during the orbit: searching where it was last seen "
                f"({search_left_s:.0f} s left before manual flight)."
            )
        else:
            warnings.append(
                "Target lost: hovering and searching for it "
                f"({lost_timeout_s:g} s before manual flight)."
            )
    if autopilot_warning is not None and mode in (Mode.TRACKING, Mode.ORBIT):
        warnings.append(autopilot_warning)
    warnings += holds
    if collection_failure is not None:
        warnings.append(f"Collection stopped: {collection_failure}")
    elif collecting and mode is Mode.LOST:
        warnings.append("Collection paused while the target is lost.")
    return warnings
