"""Who may command what, and the merge that makes one `Command` per control tick.

Priority, highest first:

1. emergency, land and stop (from any client, always): every held stroke is dropped at
   once and the autopilot is suspended; the drone hovers (or lands, or cuts its motors:
   those are the drone's own requests, sent by the caller). Only `go` (the caller also
   calls it for a new take-off) lifts the suspension: nothing else resumes automatic
   flight, whoever sends it.
2. pilot strokes, on the axes the current mode leaves to the pilot.
3. the autopilot, on the axes it commands (after `go`, or while never stopped).
4. hover, on every axis nobody commands.

Strokes: only a start opens a stroke on a pad; moves (and refreshes) keep an open
stroke alive and steer it. A move for a pad with no open stroke - none was started, it
was ended, a stop cancelled it, or the dead man expired it - is refused with
`StrokeClosed` and flies nothing: a dead stroke stays dead until a new one starts.
Sticks (`stick`) have no start: a stick opens its pad by itself, but once a stop or
the dead man cancelled it, it stays dead until it is centred (`end_stroke`).

The pilot lease: one client at a time pilots. A client that strokes while nobody
pilots becomes the pilot; the lease ends `lease_s` after the pilot's last stroke
message (start, move, refresh or end). Strokes from another client meanwhile are
refused with `PilotBusy`.

The dead man: a held stroke that is not refreshed for `dead_man_s` expires and its axes
hover (a closed tab, a dropped Wi-Fi link, a frozen phone).

The arbiter is pure: the caller passes the time (seconds, any monotonic origin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.command import ALL_AXES, AXES, Axis, Command, PartialCommand
from sketchpilot.errors import CommandRejected
from sketchpilot.sketch import Pad


class StrokeClosed(CommandRejected):
    """A move for a pad whose stroke is not open (never started, ended, stopped, expired)."""

    def __init__(self, pad: Pad, text: str) -> None:
        super().__init__(text)
        self.pad = pad


class PilotBusy(CommandRejected):
    """Another client holds the pilot lease."""

    def __init__(self, pilot_id: str) -> None:
        super().__init__(f"client {pilot_id} is piloting")
        self.pilot_id = pilot_id


@dataclass(frozen=True, slots=True)
class ArbiterParams:
    """dead_man_s: a stroke command not refreshed for this long expires (issue 4: 0.3 s).
    lease_s: the pilot lease lasts this long after the pilot's last stroke (1 s).
    """

    dead_man_s: float = 0.3
    lease_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("dead_man_s", "lease_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")


@dataclass(frozen=True, slots=True)
class _HeldStroke:
    command: Command
    refreshed_s: float


class Arbiter:
    """The pilot lease, the dead man, the stop latch and the merge by axis."""

    def __init__(self, params: ArbiterParams | None = None) -> None:
        self._params = params or ArbiterParams()
        self._pilot_id: str | None = None
        self._lease_until_s = -math.inf
        self._strokes: dict[Pad, _HeldStroke] = {}
        # (client, pad) whose stroke or stick a stop or the dead man cancelled while it
        # was held: a stick there stays dead until it is centred, even after the lease
        # ran out (its refused messages do not renew the lease).
        self._dead: set[tuple[str, Pad]] = set()
        self._stopped = False

    @property
    def params(self) -> ArbiterParams:
        return self._params

    @property
    def stopped(self) -> bool:
        """True after stop, land or emergency, until `go` (the autopilot is suspended)."""
        return self._stopped

    def pilot(self, now_s: float) -> str | None:
        """The client holding the pilot lease at `now_s`, or None."""
        if self._pilot_id is not None and now_s >= self._lease_until_s:
            self._dead.update((self._pilot_id, pad) for pad in self._strokes)
            self._pilot_id = None
            self._strokes.clear()
        return self._pilot_id

    def _check_free(self, client_id: str, now_s: float) -> None:
        pilot = self.pilot(now_s)
        if pilot is not None and pilot != client_id:
            raise PilotBusy(pilot)

    def _claim(self, client_id: str, now_s: float) -> None:
        self._check_free(client_id, now_s)
        self._pilot_id = client_id
        self._lease_until_s = now_s + self._params.lease_s

    def _expire(self, now_s: float) -> None:
        """The dead man: strokes not refreshed for `dead_man_s` close, and stay closed."""
        for pad, held in list(self._strokes.items()):
            if now_s - held.refreshed_s > self._params.dead_man_s:
                del self._strokes[pad]
                if self._pilot_id is not None:
                    self._dead.add((self._pilot_id, pad))

    def stroke(
        self, client_id: str, pad: Pad, command: Command, now_s: float, *, start: bool
    ) -> None:
        """A stroke start (start=True), or a move or refresh of the open stroke on `pad`.

        Only the pad's own axes of `command` are used.

        Raises:
            PilotBusy: another client holds the pilot lease (nothing changes).
            StrokeClosed: a move (start=False) for a pad with no open stroke, or one the
                dead man expired (nothing changes; the lease is not taken).
        """
        self._check_free(client_id, now_s)
        self._expire(now_s)
        if not start and pad not in self._strokes:
            raise StrokeClosed(
                pad,
                f"the {pad.value} pad has no open stroke (only a start opens one; a stop, a "
                f"lifted finger or {self._params.dead_man_s:g} s without a refresh ends it): "
                "start a new stroke",
            )
        self._claim(client_id, now_s)
        self._dead.discard((client_id, pad))
        self._strokes[pad] = _HeldStroke(command, now_s)

    def stick(self, client_id: str, pad: Pad, command: Command, now_s: float) -> None:
        """A stick held off centre on `pad`: opens or refreshes that pad's stroke.

        Raises:
            PilotBusy: another client holds the pilot lease (nothing changes).
            StrokeClosed: a stop or the dead man cancelled this stick: centre it first.
        """
        self._check_free(client_id, now_s)
        self._expire(now_s)
        if (client_id, pad) in self._dead:
            raise StrokeClosed(
                pad, f"the {pad.value} stick was stopped: centre it to fly with it again"
            )
        self._claim(client_id, now_s)
        self._strokes[pad] = _HeldStroke(command, now_s)

    def end_stroke(self, client_id: str, pad: Pad, now_s: float) -> None:
        """The finger lifted: that pad's axes hover now; the lease runs on from here.

        Raises:
            PilotBusy: another client holds the pilot lease (nothing changes).
        """
        self._claim(client_id, now_s)
        self._strokes.pop(pad, None)
        self._dead.discard((client_id, pad))

    def drop_client(self, client_id: str) -> None:
        """A client went away: if it was the pilot, its strokes end and the lease with them."""
        self._dead = {(owner, pad) for owner, pad in self._dead if owner != client_id}
        if self._pilot_id == client_id:
            self._pilot_id = None
            self._lease_until_s = -math.inf
            self._strokes.clear()

    def stop(self) -> None:
        """Hover now: drop every held stroke and suspend the autopilot until `go`."""
        if self._pilot_id is not None:
            self._dead.update((self._pilot_id, pad) for pad in self._strokes)
        self._strokes.clear()
        self._stopped = True

    def go(self) -> None:
        """Resume the autopilot that a stop (or land, or emergency) suspended."""
        self._stopped = False

    def pilot_command(self, now_s: float) -> PartialCommand:
        """The pilot's live (not expired) strokes merged by pad axes; None where no stroke."""
        self.pilot(now_s)
        self._expire(now_s)
        values: dict[str, float] = {}
        for pad, held in self._strokes.items():
            for axis in pad.axes:
                values[axis] = getattr(held.command, axis)
        return PartialCommand(**values)

    def command(
        self,
        now_s: float,
        autopilot: PartialCommand | None = None,
        pilot_axes: frozenset[Axis] = ALL_AXES,
    ) -> Command:
        """The command to fly at `now_s`: pilot on `pilot_axes` > autopilot > hover."""
        base = Command.hover()
        if autopilot is not None and not self._stopped:
            base = autopilot.over(base)
        pilot = self.pilot_command(now_s)
        mine = {axis: v for axis, v in zip(AXES, pilot.as_tuple(), strict=True) if v is not None}
        allowed = {axis: v for axis, v in mine.items() if axis in pilot_axes}
        return PartialCommand(**allowed).over(base)
