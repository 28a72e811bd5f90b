"""What a `TelloSession` reports: its link phase, command outcomes, state samples, a
lost link, and flight-phase changes (`phases.PhaseChanged`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from sketchpilot.drone.api import DroneState
from sketchpilot.drone.tello.commands import Reply, TelloCommand
from sketchpilot.drone.tello.phases import PhaseChanged
from sketchpilot.drone.tello.state import TelloState
from sketchpilot.errors import SketchpilotError


class SessionPhase(enum.Enum):
    """Where the session's link stands (its `phase`)."""

    IDLE = "idle"
    CONNECTING = "connecting"
    CONNECTED = "connected"
    LOST = "lost"


@dataclass(frozen=True, slots=True)
class CommandDone:
    """The drone answered ``ok`` or a value to request `request_id`."""

    request_id: int
    command: TelloCommand
    reply: Reply


@dataclass(frozen=True, slots=True)
class CommandFailed:
    """Request `request_id` failed: refused (`TelloCommandError`), unanswered
    (`CommandTimeout`), garbled (`TelloReplyError`), cancelled (`CommandRejected`) or
    cut off (`LinkLost`)."""

    request_id: int
    command: TelloCommand
    error: SketchpilotError


@dataclass(frozen=True, slots=True)
class StateReceived:
    """A state sample, and the flight phase once it was taken into account."""

    state: TelloState
    time_s: float
    phase: DroneState


@dataclass(frozen=True, slots=True)
class LinkDown:
    """No state for `silence_s`: the session is over."""

    silence_s: float


Event = CommandDone | CommandFailed | StateReceived | LinkDown | PhaseChanged

__all__ = [
    "CommandDone",
    "CommandFailed",
    "Event",
    "LinkDown",
    "PhaseChanged",
    "SessionPhase",
    "StateReceived",
]
