"""The flight modes and their state machine, as a table.

- MANUAL: the pilot's strokes only.
- TRACKING: the paper's semi-autonomous mode. The autopilot owns yaw and altitude and
  keeps the target centred; the pilot keeps the translation pad (strafing circles the
  object), except that the distance guard may take forward motion away.
- ORBIT: the autopilot circles the target by itself (every axis).
- LOST: the tracker lost the target. Hover and keep trying to re-acquire; after the
  flight's lost timeout, fall back to MANUAL.

Stop leaves any autonomous mode at once (to MANUAL, hovering) and remembers it; go
resumes it. Events the machine does not expect in a mode either do nothing (events the
system raises, such as a late "target lost") or are refused with `ModeRefused` (requests
from a user, such as an orbit with no target).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from sketchpilot.command import ALL_AXES, Axis
from sketchpilot.errors import CommandRejected


class Mode(enum.Enum):
    MANUAL = "manual"
    TRACKING = "tracking"
    ORBIT = "orbit"
    LOST = "lost"

    @property
    def autonomous(self) -> bool:
        return self is not Mode.MANUAL

    @property
    def collecting(self) -> bool:
        """Images are collected in this mode (collection pauses while LOST)."""
        return self in (Mode.TRACKING, Mode.ORBIT)

    @property
    def pilot_axes(self) -> frozenset[Axis]:
        """The Command axes the pilot's strokes may set in this mode."""
        return _PILOT_AXES[self]


_PILOT_AXES: dict[Mode, frozenset[Axis]] = {
    Mode.MANUAL: ALL_AXES,
    Mode.TRACKING: frozenset({Axis.ROLL, Axis.PITCH}),
    Mode.ORBIT: frozenset(),
    # While lost the autopilot commands hover, but the pilot may fly to find the target.
    Mode.LOST: ALL_AXES,
}


class ModeEvent(enum.Enum):
    # Requests from a user.
    SELECT = "select"  # a target box was drawn and the tracker initialised on it
    ORBIT = "orbit"  # start circling the tracked target
    STOP = "stop"  # hover now, leave the autonomous mode
    GO = "go"  # resume the mode that stop left
    RELEASE = "release"  # forget the target (deselect, land, emergency)
    # Raised by the flight itself.
    TARGET_LOST = "target_lost"
    REACQUIRED = "reacquired"
    LOST_TIMEOUT = "lost_timeout"
    ORBIT_DONE = "orbit_done"


USER_EVENTS = frozenset(
    {ModeEvent.SELECT, ModeEvent.ORBIT, ModeEvent.STOP, ModeEvent.GO, ModeEvent.RELEASE}
)


class ModeRefused(CommandRejected):
    """A user asked for a mode change that the current mode does not allow."""


# Where each (mode, event) leads. `None` means "the remembered autonomous mode" (the
# mode before LOST for REACQUIRED, the mode that stop left for GO). A pair missing here
# is ignored for events the system raises and refused for user requests.
TRANSITIONS: dict[tuple[Mode, ModeEvent], Mode | None] = {
    (Mode.MANUAL, ModeEvent.SELECT): Mode.TRACKING,
    (Mode.MANUAL, ModeEvent.GO): None,
    (Mode.MANUAL, ModeEvent.STOP): Mode.MANUAL,
    (Mode.MANUAL, ModeEvent.RELEASE): Mode.MANUAL,
    (Mode.TRACKING, ModeEvent.SELECT): Mode.TRACKING,
    (Mode.TRACKING, ModeEvent.ORBIT): Mode.ORBIT,
    (Mode.TRACKING, ModeEvent.STOP): Mode.MANUAL,
    (Mode.TRACKING, ModeEvent.GO): Mode.TRACKING,
    (Mode.TRACKING, ModeEvent.RELEASE): Mode.MANUAL,
    (Mode.TRACKING, ModeEvent.TARGET_LOST): Mode.LOST,
    (Mode.ORBIT, ModeEvent.SELECT): Mode.TRACKING,
    (Mode.ORBIT, ModeEvent.ORBIT): Mode.ORBIT,
    (Mode.ORBIT, ModeEvent.STOP): Mode.MANUAL,
    (Mode.ORBIT, ModeEvent.GO): Mode.ORBIT,
    (Mode.ORBIT, ModeEvent.RELEASE): Mode.MANUAL,
    (Mode.ORBIT, ModeEvent.TARGET_LOST): Mode.LOST,
    (Mode.ORBIT, ModeEvent.ORBIT_DONE): Mode.TRACKING,
    (Mode.LOST, ModeEvent.SELECT): Mode.TRACKING,
    (Mode.LOST, ModeEvent.STOP): Mode.MANUAL,
    (Mode.LOST, ModeEvent.GO): Mode.LOST,
    (Mode.LOST, ModeEvent.RELEASE): Mode.MANUAL,
    (Mode.LOST, ModeEvent.REACQUIRED): None,
    (Mode.LOST, ModeEvent.LOST_TIMEOUT): Mode.MANUAL,
}

_REFUSALS: dict[ModeEvent, str] = {
    ModeEvent.ORBIT: "no target is tracked: draw a box around the object first",
}


@dataclass(frozen=True, slots=True)
class ModeState:
    """The current mode and the autonomous mode to come back to.

    resume: after STOP, the mode GO resumes; while LOST, the mode re-acquisition returns
    to. None when there is nothing to come back to.

    Raises:
        ValueError: resume is not TRACKING or ORBIT (or None).
    """

    mode: Mode = Mode.MANUAL
    resume: Mode | None = None

    def __post_init__(self) -> None:
        if self.resume not in (None, Mode.TRACKING, Mode.ORBIT):
            raise ValueError(f"can only resume TRACKING or ORBIT, not {self.resume}")

    def on(self, event: ModeEvent) -> ModeState:
        """The state after `event`.

        Raises:
            ModeRefused: a user request the current mode does not allow.
        """
        key = (self.mode, event)
        if key not in TRANSITIONS:
            if event in USER_EVENTS:
                reason = _REFUSALS.get(event, "not possible now")
                raise ModeRefused(f"cannot {event.value} in {self.mode.value} mode: {reason}")
            return self
        target = TRANSITIONS[key]
        if event is ModeEvent.RELEASE or event is ModeEvent.LOST_TIMEOUT:
            return ModeState(Mode.MANUAL, None)
        if target is None:
            return ModeState(self.resume, None) if self.resume is not None else ModeState()
        if target is Mode.MANUAL or target is Mode.LOST:
            # STOP or TARGET_LOST: remember the autonomous mode to come back to (STOP
            # while LOST remembers what was lost).
            resume = self.mode if self.mode in (Mode.TRACKING, Mode.ORBIT) else self.resume
            return ModeState(target, resume)
        return ModeState(target, None)
