"""What the page tells the pilot about the flight: the warnings of the state message,
the text of each mode change, and the flight's notices.

Pure: `flight_warnings` is given the facts (the mode, the orbit's search, the
autopilot's own warning, the holds, the collection) and returns the texts, in the order
the page shows them. `FlightNotices` sends each notice to the bus and keeps the newest
ones, and a one-off text (an orbit's end, say) shown among the warnings for a while.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from sketchpilot.control.modes import Mode
from sketchpilot.events import Event, FlightNotice, NoticeCode

log = logging.getLogger(__name__)

# How many of the newest notices `FlightNotices.events` keeps.
KEPT_NOTICES = 100

MODE_TEXT = {
    Mode.MANUAL: "Manual flight.",
    Mode.TRACKING: "Tracking the target: yaw and altitude follow it.",
    Mode.ORBIT: "Orbit: framing the target, then circling it.",
    # (said on the ground too: the state's warning says whether it hovers)
    Mode.LOST: "Target lost: searching for it.",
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
    grounded: bool = False,
) -> list[str]:
    """The flight's warnings now.

    search_left_s: while an orbit searches for its lost target, the seconds left (None:
    no orbit search). autopilot_warning: the newest decision's (too close, say). holds:
    the holds' own warnings (`Holds.warnings`). collection_failure: why the collection
    stopped, if it failed. grounded: the drone is on the ground (it hovers nowhere).
    """
    warnings: list[str] = []
    if mode is Mode.LOST:
        if search_left_s is not None:
            warnings.append(
                "Target lost during the orbit: searching where it was last seen "
                f"({search_left_s:.0f} s left before manual flight)."
            )
        else:
            doing = "searching" if grounded else "hovering and searching"
            warnings.append(
                f"Target lost: {doing} for it ({lost_timeout_s:g} s before manual flight)."
            )
    if autopilot_warning is not None and mode in (Mode.TRACKING, Mode.ORBIT):
        warnings.append(autopilot_warning)
    warnings += holds
    if collection_failure is not None:
        warnings.append(f"Collection stopped: {collection_failure}")
    elif collecting and mode is Mode.LOST:
        warnings.append("Collection paused while the target is lost.")
    return warnings


class FlightNotices:
    """publish: the station's bus (None: the notices are only kept and logged)."""

    def __init__(self, publish: Callable[[Event], None] | None) -> None:
        self.publish = publish
        self.events: list[FlightNotice] = []
        self._shown: tuple[str, float] | None = None

    def emit(self, now_s: float, code: NoticeCode, text: str) -> None:
        """Tell the users (through the bus) and the log."""
        event = FlightNotice(now_s, code, text)
        self.events.append(event)
        del self.events[:-KEPT_NOTICES]
        log.info("%s: %s", code.value, text)
        if self.publish is not None:
            self.publish(event)

    def show(self, text: str, until_s: float) -> None:
        """Show `text` among the warnings until `until_s` (the flight's clock)."""
        self._shown = (text, until_s)

    def clear_shown(self) -> None:
        """Stop showing the one-off text (if any)."""
        self._shown = None

    def shown(self, now_s: float) -> str | None:
        """The one-off text shown now, if any."""
        if self._shown is None:
            return None
        text, until_s = self._shown
        if now_s < until_s:
            return text
        self._shown = None
        return None
