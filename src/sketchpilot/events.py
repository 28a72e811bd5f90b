"""What the station tells its listeners: typed events, and the bus they travel on.

The station (`sketchpilot.control.station`) publishes every event below on one
`EventBus`; the web page, the flight log, the studies and the headless runner subscribe.
Listeners only listen: they get frozen values and nothing to call back into.

- `Decision`: the command flown at one control tick (100 a second), with its source
  per axis.
- `Tracked`: the tracker's result for one camera frame, and the flight's mode.
- `ModeChanged`: the flight's mode now (published at the start and on every change).
- `FlightNotice`: something the users should hear about now (a mode change, the
  target too close, tracking or collection failed, the link lost).
- `UserAction`: what a user did that the log keeps (who pilots, a selection, stop and
  go, take-off, landing, emergency, reset).

This module sits below `control/` and `log/`: it imports only the value types it
carries, so both sides can name the events without knowing each other.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

from sketchpilot.command import AXES, Axis, Command
from sketchpilot.drone.api import Frame
from sketchpilot.vision.tracker import TrackResult

log = logging.getLogger(__name__)


class Source(enum.Enum):
    """Who set an axis of the command flown (the arbiter's priorities, highest first)."""

    SAFETY = "safety"  # the stop latch, or the flight's own hover (target lost)
    PILOT = "pilot"  # a held stroke or stick, on an axis the mode leaves to the pilot
    AUTOPILOT = "autopilot"  # tracking or orbit
    HOVER = "hover"  # nobody commands the axis: zero


@dataclass(frozen=True, slots=True)
class Decision:
    """The command flown at `time_s` and who set each axis.

    sources: one per axis, in `AXES` order. source: who flew the tick as a whole, the
    flight log's label: SAFETY while a stop holds the drone, PILOT when any axis is the
    pilot's, AUTOPILOT while the autopilot steers, HOVER otherwise.

    Raises:
        ValueError: a time that is not finite, or not one source per axis.
    """

    time_s: float
    command: Command
    sources: tuple[Source, Source, Source, Source]
    source: Source

    def __post_init__(self) -> None:
        if not math.isfinite(self.time_s):
            raise ValueError(f"time_s must be finite, got {self.time_s!r}")
        if len(self.sources) != len(AXES) or not all(isinstance(s, Source) for s in self.sources):
            raise ValueError(f"sources must be one Source per axis, got {self.sources!r}")

    def source_of(self, axis: Axis) -> Source:
        return self.sources[AXES.index(axis.value)]


@dataclass(frozen=True, slots=True)
class Tracked:
    """The tracker's result for `frame`, and the flight's mode after it (a `Mode`)."""

    frame: Frame
    result: TrackResult
    mode: enum.Enum


@dataclass(frozen=True, slots=True)
class ModeChanged:
    """The flight's mode (a `Mode`) from `time_s` on."""

    time_s: float
    mode: enum.Enum


class NoticeCode(enum.Enum):
    """What a `FlightNotice` is about (scripts read the code, people the text)."""

    MODE = "mode"  # the flight's mode changed
    TOO_CLOSE = "too_close"
    TRACKING_FAILED = "tracking_failed"
    COLLECTION_FAILED = "collection_failed"
    LINK_LOST = "link_lost"
    # The orbit's progress: framing, circling once framed, searching after a loss, found
    # again, given up, cancelled, done, and every side photographed.
    ORBIT_FRAMING = "orbit_framing"
    ORBIT_CIRCLING = "orbit_circling"
    ORBIT_SEARCH = "orbit_search"
    ORBIT_RESUMED = "orbit_resumed"
    ORBIT_GAVE_UP = "orbit_gave_up"
    ORBIT_FAILED = "orbit_failed"
    ORBIT_DONE = "orbit_done"
    ALL_ROUND = "all_round"


@dataclass(frozen=True, slots=True)
class FlightNotice:
    """Something the users should hear about now: a code for scripts, a text for people."""

    time_s: float
    code: NoticeCode
    text: str


class ActionCode(enum.Enum):
    """What a user did (`UserAction`)."""

    PILOT = "pilot"  # who pilots changed (text: their name, "" for nobody)
    SELECT = "select"  # a target box was selected
    STOP = "stop"
    GO = "go"
    TAKEOFF = "takeoff"
    LAND = "land"
    EMERGENCY = "emergency"
    RESET = "reset"


@dataclass(frozen=True, slots=True)
class UserAction:
    """A user's action the flight log keeps. text: for people (the pilot's name for PILOT)."""

    time_s: float
    code: ActionCode
    text: str


Event = Decision | Tracked | ModeChanged | FlightNotice | UserAction
Listener = Callable[[Event], None]


class EventBus:
    """Delivers each published event to every listener, in the order they subscribed.

    Publishing never raises: a listener that fails is logged (once until it works
    again) and the others still hear the event, so a broken log or page cannot stop
    the control loop that publishes.
    """

    def __init__(self) -> None:
        self._listeners: list[Listener] = []
        self._failing: set[int] = set()

    def subscribe(self, listener: Listener) -> Callable[[], None]:
        """Hear every event from now on; returns the call that stops it."""
        self._listeners.append(listener)

        def unsubscribe() -> None:
            if listener in self._listeners:
                self._listeners.remove(listener)

        return unsubscribe

    def publish(self, event: Event) -> None:
        for listener in tuple(self._listeners):
            try:
                listener(event)
            except Exception:
                if id(listener) not in self._failing:
                    log.exception("a listener failed on %s", type(event).__name__)
                self._failing.add(id(listener))
            else:
                self._failing.discard(id(listener))
