"""`FlightModes`: the flight's mode machine, on the flight's clock.

The transitions are `modes.py`'s table; this adds what happens on a transition (a
change of mode is published as `ModeChanged` and told in words; entering TRACKING ends
an orbit still set up), what each tracked frame means for the mode (the target lost,
found again: an orbit's search starts or resumes the orbit, `orbit_watch.py`), and the
time LOST began, so that a search is given up after its timeout.
"""

from __future__ import annotations

from collections.abc import Callable

from sketchpilot.command import PartialCommand
from sketchpilot.control.advice import MODE_TEXT, FlightNotices
from sketchpilot.control.autopilot import Autopilot
from sketchpilot.control.modes import Mode, ModeEvent, ModeState
from sketchpilot.control.orbit_watch import OrbitWatch
from sketchpilot.events import Event, ModeChanged, NoticeCode
from sketchpilot.vision.tracker import TrackResult


class FlightModes:
    """autopilot, watch: the flight's (its orbit ends on entering TRACKING; the watch
    searches for a target lost during an orbit). notices: where the mode's changes are
    told. publish: the station's bus (None: not published). lost_timeout_s: how long
    LOST lasts outside an orbit's search. notice_s: how long a one-off text is shown.
    """

    def __init__(
        self,
        autopilot: Autopilot,
        watch: OrbitWatch,
        notices: FlightNotices,
        publish: Callable[[Event], None] | None,
        *,
        lost_timeout_s: float,
        notice_s: float,
    ) -> None:
        self._autopilot = autopilot
        self._watch = watch
        self._notices = notices
        self._publish = publish
        self._lost_timeout_s = lost_timeout_s
        self._notice_s = notice_s
        self.state = ModeState()
        # When the target was lost (None: not LOST, or LOST with no clock running).
        self.lost_since_s: float | None = None

    @property
    def mode(self) -> Mode:
        return self.state.mode

    def on(self, event: ModeEvent, now_s: float) -> None:
        """Apply `event` (raises `ModeRefused`, with the reason, where it does not apply)."""
        before = self.state
        self.state = before.on(event)
        mode = self.state.mode
        if mode is Mode.TRACKING and self._autopilot.orbit is not None:
            self._autopilot.stop_orbit()
        if mode is not before.mode:
            if self._publish is not None:
                self._publish(ModeChanged(now_s, mode))
            self._notices.emit(now_s, NoticeCode.MODE, MODE_TEXT[mode])

    def on_result(self, result: TrackResult, now_s: float, last: PartialCommand | None) -> bool:
        """A frame was tracked; True when the target was just lost (the last decision no
        longer holds). last: the command flown on the target, where the orbit's search
        starts from. A held frame (`TrackResult.held`) keeps a target but never finds a
        lost one again: only ok frames do (a search would lock onto what hid it)."""
        mode = self.state.mode
        found = self._watch.seen(result.ok, now_s)
        if found and mode is Mode.LOST:
            self.lost_since_s = None
            self.on(ModeEvent.REACQUIRED, now_s)
            resumed = self._watch.found(self._autopilot)
            if resumed is not None:
                self._notices.emit(now_s, NoticeCode.ORBIT_RESUMED, resumed)
        elif not result.on_target and mode in (Mode.TRACKING, Mode.ORBIT):
            self.lost_since_s = now_s
            searching = (
                self._watch.lost(self._autopilot, now_s, last) if mode is Mode.ORBIT else None
            )
            self.on(ModeEvent.TARGET_LOST, now_s)
            if searching is not None:
                self._notices.emit(now_s, NoticeCode.ORBIT_SEARCH, searching)
            return True
        return False

    def selected(self) -> None:
        """A new target: no loss is pending, and a one-off text about the last one (it
        was not found again, say) goes at once."""
        self.lost_since_s = None
        self._notices.clear_shown()

    def give_up(self, now_s: float) -> bool:
        """True (once) when LOST has lasted its timeout: the mode is then MANUAL and the
        users are told; the caller forgets the target."""
        since = self.lost_since_s
        if self.state.mode is not Mode.LOST or since is None:
            return False
        search = self._watch.search
        timeout_s = self._lost_timeout_s if search is None else search.total_s
        if now_s - since < timeout_s:
            return False
        self.lost_since_s = None
        status = self._autopilot.orbit_status()
        self._autopilot.stop_orbit()
        self.on(ModeEvent.LOST_TIMEOUT, now_s)
        text = "Target not found again: back to manual flight. Select it again to track."
        if search is not None and status is not None:
            text = self._watch.gave_up(status.turned_deg, search.total_s)
            self._notices.emit(now_s, NoticeCode.ORBIT_GAVE_UP, text)
        # Long enough to read what to try.
        self._notices.show(text, now_s + 3 * self._notice_s)
        return True
