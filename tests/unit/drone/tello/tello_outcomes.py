"""What the Tello pair tests read from a session's events."""

from __future__ import annotations

from collections.abc import Sequence

from sketchpilot.drone.tello.events import CommandDone, CommandFailed, Event


def outcome(events: Sequence[Event], request_id: int) -> CommandDone | CommandFailed:
    """The one outcome of request `request_id` among `events`."""
    found = [
        e
        for e in events
        if isinstance(e, (CommandDone, CommandFailed)) and e.request_id == request_id
    ]
    assert len(found) == 1, found
    return found[0]
