"""One control tick's `Decision`: the arbiter's merged command and who set each axis.

The arbiter merges by axis (`control/arbiter.py`: stop > pilot on the mode's axes >
autopilot > hover); `decide` asks it for that command and labels each axis with the
rule that set it, so that nobody downstream (the flight log, the page, a fleet node)
has to work out afterwards who flew, or ask the arbiter again.

Pure: the caller passes the time.
"""

from __future__ import annotations

from sketchpilot.command import ALL_AXES, AXES, Axis, PartialCommand
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.events import Decision, Source


def decide(
    arbiter: Arbiter,
    now_s: float,
    autopilot: PartialCommand | None = None,
    pilot_axes: frozenset[Axis] = ALL_AXES,
    *,
    steering: bool = False,
) -> Decision:
    """The command to fly at `now_s`, with its sources.

    autopilot: the assist's axes for this tick (None: no assist, or MANUAL).
    pilot_axes: the axes the mode leaves to the pilot.
    steering: the autopilot is steering (TRACKING, ORBIT); False while its axes only
        hold a hover of its own (target lost), which is a safety hover.
    """
    command = arbiter.command(now_s, autopilot, pilot_axes)
    # The same time as the merge: this expires nothing the merge did not.
    held = arbiter.pilot_command(now_s).as_tuple()
    wanted = (autopilot or PartialCommand()).as_tuple()
    stopped = arbiter.stopped
    sources: list[Source] = []
    for axis, pilot, auto in zip(AXES, held, wanted, strict=True):
        if pilot is not None and axis in pilot_axes:
            sources.append(Source.PILOT)
        elif auto is not None:
            sources.append(Source.AUTOPILOT if steering and not stopped else Source.SAFETY)
        else:
            sources.append(Source.HOVER)
    if stopped and command.is_hover:
        source = Source.SAFETY
    elif Source.PILOT in sources:
        source = Source.PILOT
    elif steering:
        source = Source.AUTOPILOT
    elif Source.SAFETY in sources:
        source = Source.SAFETY
    else:
        source = Source.HOVER
    s0, s1, s2, s3 = sources
    return Decision(now_s, command, (s0, s1, s2, s3), source)
