"""The Tello command channel as a sans-I/O state machine.

`TelloSession` is fed reply and state datagrams and the time, and returns events and
datagrams to send; it never touches a socket or a clock (the transport pumps it). It
keeps the rules a Tello client must keep (Tello SDK guide; DJITelloPy; tello_ros):

- One command in flight at a time: the next one is sent when the reply comes. Replies
  carry no id, so this is the only way to tell which command a reply answers.
- Each command has a deadline, 7 s (20 s for ``takeoff``, whose reply comes once the
  drone is up); within it the command is sent `attempts` times, evenly spaced, so a lost
  datagram costs a fraction of the deadline rather than all of it. ``takeoff`` and
  ``land`` take seconds before their reply, and a copy would be answered ``error``
  (taken for the first one's reply): at their send times the heights decide whether
  they were lost (sent again), are done (their ``ok`` lost: waiting on would hold the
  keep-alive back until the auto-land) or under way (`FlightPhases.unanswered`).
- ``rc`` goes out at once, never queued and never waiting for a reply, at the caller's
  rate (capped at `rc_max_rate_hz`); the newest setpoint is resent every
  `rc_resend_interval_s`, and when the caller stops refreshing it for `rc_expiry_s` the
  session streams ``rc 0 0 0 0`` (hover) for as long again, then stops streaming.
- A Tello lands by itself after 15 s without a command: when nothing was sent for
  `keepalive_interval_s` (5 s) and no command waits for its reply, the session sends
  ``battery?`` (a drone busy with a command does not count the time).
- Replies cannot be told apart, so a reply is taken for the command in flight; one
  that comes with nothing in flight is counted in `ignored_datagrams` and dropped.
  This assumes the drone does not answer ``rc``, as DJITelloPy and tello_ros do.
- The link is lost when no state datagram came for `link_timeout_s` (2 s).
- ``emergency`` jumps the queue: it is sent at once, the command in flight and the
  queued ones are cancelled, and replies that arrive in the next `emergency_quiet_s`
  are not taken for a later command's.
- The flight phase is the session's (`flight_phase`, `phases.py`): `takeoff`, `land`,
  `fly` and `emergency` move it, their outcomes and the heights in the state correct
  it (`PhaseChanged`). A session that lost its link can `connect` again and keeps it;
  a ``land`` or ``emergency`` asked meanwhile goes first once the drone answers.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from sketchpilot.drone.api import DroneState
from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello.commands import Reply, ReplyKind, TelloCommand, TelloReplyError, Verb
from sketchpilot.drone.tello.events import (
    CommandDone,
    CommandFailed,
    Event,
    LinkDown,
    SessionPhase,
    StateReceived,
)
from sketchpilot.drone.tello.phases import FlightPhases, Unanswered
from sketchpilot.drone.tello.state import TelloStateError, parse_state
from sketchpilot.drone.tello.timing import TelloSessionConfig
from sketchpilot.drone.tello.timing import due as _due
from sketchpilot.errors import CommandRejected, CommandTimeout, LinkLost, SketchpilotError

_HOVER = cmds.rc(0, 0, 0, 0)


@dataclass(slots=True)
class _Pending:
    request_id: int
    command: TelloCommand
    timeout_s: float
    deadline_s: float = math.inf
    next_send_s: float = math.inf
    sends_left: int = 0
    sent_height_m: float = 0.0


class TelloSession:
    """The driver's side of UDP 8889/8890 (see the module docstring for the rules)."""

    def __init__(self, config: TelloSessionConfig | None = None) -> None:
        self.config = config if config is not None else TelloSessionConfig()
        self._phase = SessionPhase.IDLE
        self._outbox: list[bytes] = []
        self._queue: deque[_Pending] = deque()
        self._inflight: _Pending | None = None
        self._next_id = 1
        self._connect_id: int | None = None
        self._last_sent_s = -math.inf
        self._last_state_s = -math.inf
        self._quiet_until_s = -math.inf
        self._rc: TelloCommand = cmds.rc(0, 0, 0, 0)
        self._rc_streaming = False
        self._rc_dirty = False
        self._rc_set_s = -math.inf
        self._rc_sent_s = -math.inf
        self._flight = FlightPhases()
        self.ignored_datagrams = 0
        """Datagrams dropped: state that did not parse, replies nobody waited for."""

    @property
    def phase(self) -> SessionPhase:
        return self._phase

    @property
    def flight_phase(self) -> DroneState:
        return self._flight.phase

    @property
    def busy(self) -> bool:
        """A command is in flight or queued."""
        return self._inflight is not None or bool(self._queue)

    @property
    def last_state_s(self) -> float:
        return self._last_state_s

    def datagrams_to_send(self) -> list[bytes]:
        """Take the datagrams the session wants sent to the drone's command port."""
        out, self._outbox = self._outbox, []
        return out

    # -- requests ---------------------------------------------------------------

    def connect(self, now_s: float) -> int:
        """Send ``command`` (enter SDK mode); the session is connected on its ``ok``.
        After a lost link this starts again, the flight phase kept.

        Raises:
            CommandRejected: already connecting or connected.
        """
        if self._phase not in (SessionPhase.IDLE, SessionPhase.LOST):
            raise CommandRejected(f"the session is already {self._phase.value}")
        self._phase = SessionPhase.CONNECTING
        self._connect_id = self._enqueue(cmds.command(), now_s)
        return self._connect_id

    def request(self, command: TelloCommand, now_s: float) -> int:
        """Queue a command that expects a reply; returns its request id.

        Its outcome comes later as `CommandDone` or `CommandFailed` with that id.

        Raises:
            CommandRejected: `command` is ``rc`` or ``emergency`` (use `rc` and
                `emergency`), or the session is not connected.
            LinkLost: the link was lost.
        """
        if not command.expects_reply:
            raise CommandRejected(f"{command.verb.value!r} is not a queued command")
        self._check_connected()
        return self._enqueue(command, now_s)

    def rc(
        self,
        left_right_pct: int,
        forward_back_pct: int,
        up_down_pct: int,
        yaw_pct: int,
        now_s: float,
    ) -> None:
        """Set the stick setpoint (each -100..100) and send it now (rate permitting).

        Raises:
            ValueError: a value is out of range.
            CommandRejected, LinkLost: as for `request`.
        """
        setpoint = cmds.rc(left_right_pct, forward_back_pct, up_down_pct, yaw_pct)
        self._check_connected()
        self._rc = setpoint
        self._rc_set_s = now_s
        self._rc_streaming = True
        self._rc_dirty = True
        self._send_rc_if_due(now_s)

    def takeoff(self, now_s: float) -> int:
        """Queue ``takeoff``: TAKING_OFF until its outcome. Returns its request id.
        Raises CommandRejected (in the air, landing, not connected) or LinkLost."""
        self._flight.check_takeoff()
        request_id = self.request(cmds.takeoff(), now_s)
        self._flight.takeoff_sent()
        return request_id

    def land(self, now_s: float) -> int | None:
        """Stop the sticks and queue ``land``: LANDING until its outcome. Returns its
        request id, or None when not in the air or not connected (after a lost link it
        goes first once the drone answers again)."""
        if not self._flight.can_land():
            return None
        self.stop_rc()
        self._flight.land_sent()
        if self._phase is not SessionPhase.CONNECTED:
            self._flight.owed = Verb.LAND
            return None
        return self.request(cmds.land(), now_s)

    def fly(self, values: tuple[int, int, int, int], now_s: float) -> bool:
        """The sticks as `rc`, when connected and flying or hovering (else nothing is
        sent: False). All zero is hovering, anything else flying. Raises ValueError: a
        value out of range."""
        if self._phase is not SessionPhase.CONNECTED or not self._flight.can_fly():
            return False
        self.rc(*values, now_s=now_s)
        self._flight.flown(hover=not any(values))
        return True

    def reset(self) -> None:
        """Out of an emergency stop or a crash: LANDED (a Tello needs nothing sent)."""
        self._flight.reset()

    def stop_rc(self) -> None:
        """Stop streaming the stick setpoint, sending nothing (before ``land``: the
        drone ignores sticks while landing, and no rc then overlaps its reply)."""
        self._rc = _HOVER
        self._rc_streaming = False
        self._rc_dirty = False

    def emergency(self, now_s: float) -> list[Event]:
        """Send ``emergency`` now, ahead of everything; cancel the pending commands.

        Allowed in every phase: stopping the motors is always worth a try (and it is
        sent again once a lost link is back).
        """
        self._send(cmds.emergency().encode(), now_s)
        self._flight.emergency()
        if self._phase is not SessionPhase.CONNECTED:
            self._flight.owed = Verb.EMERGENCY
        self.stop_rc()
        self._quiet_until_s = now_s + self.config.emergency_quiet_s
        cancelled = CommandRejected("cancelled by an emergency stop")
        return self._fail_all(cancelled)

    # -- input from the drone ------------------------------------------------------

    def on_reply(self, data: bytes, now_s: float) -> list[Event]:
        """A datagram from the drone's command port."""
        pending = self._inflight
        if pending is None or now_s < self._quiet_until_s:
            self.ignored_datagrams += 1
            return []
        self._inflight = None
        try:
            reply = cmds.parse_reply(data)
        except TelloReplyError as exc:
            events: list[Event] = [CommandFailed(pending.request_id, pending.command, exc)]
        else:
            try:
                reply.check(pending.command)
            except cmds.TelloCommandError as exc:
                events = [CommandFailed(pending.request_id, pending.command, exc)]
            else:
                events = [CommandDone(pending.request_id, pending.command, reply)]
        if pending.request_id == self._connect_id:
            self._on_connect_outcome(events[0], now_s)
        self._pump(now_s)
        return self._with_phases(events)

    def on_state(self, data: bytes, now_s: float) -> list[Event]:
        """A datagram on the state port; ones that do not parse are counted and dropped
        (the first one after ``command`` can be the text ``ok``)."""
        try:
            state = parse_state(data)
        except TelloStateError:
            self.ignored_datagrams += 1
            return []
        if self._phase is SessionPhase.LOST:
            return []
        self._last_state_s = now_s
        change = self._flight.on_state(state)
        received = StateReceived(state, now_s, self._flight.phase)
        return [received] if change is None else [change, received]

    # -- time ----------------------------------------------------------------------

    def next_deadline_s(self) -> float | None:
        """When `on_timer` must next be called, or None when nothing is waiting on time."""
        if self._phase is SessionPhase.LOST:
            return None
        times: list[float] = []
        if self._inflight is not None:
            times += [self._inflight.next_send_s, self._inflight.deadline_s]
        elif self._queue:
            times.append(self._quiet_until_s)
        if self._rc_streaming:
            if self._rc_dirty:
                times.append(self._rc_sent_s + 1.0 / self.config.rc_max_rate_hz)
            times.append(self._rc_sent_s + self.config.rc_resend_interval_s)
            times.append(self._rc_set_s + self.config.rc_expiry_s)
        if self._phase is SessionPhase.CONNECTED:
            if not self.busy:  # a command waiting for its reply holds the keep-alive back
                times.append(self._last_sent_s + self.config.keepalive_interval_s)
            times.append(self._last_state_s + self.config.link_timeout_s)
        finite = [t for t in times if t < math.inf]
        return min(finite) if finite else None

    def on_timer(self, now_s: float) -> list[Event]:
        """Do what is due at `now_s`: link check, retries and timeouts, rc, keep-alive."""
        events: list[Event] = []
        if self._phase is SessionPhase.LOST:
            return events
        if self._phase is SessionPhase.CONNECTED and _due(
            self._last_state_s + self.config.link_timeout_s, now_s
        ):
            silence_s = now_s - self._last_state_s
            self._phase = SessionPhase.LOST
            self._rc_streaming = False
            events += self._fail_all(LinkLost(f"no state from the Tello for {silence_s:.1f} s"))
            events.append(LinkDown(silence_s))
            return self._with_phases(events)
        pending = self._inflight
        if pending is not None:
            if _due(pending.deadline_s, now_s):
                self._inflight = None
                timeout = CommandTimeout(pending.command.text, pending.timeout_s)
                events.append(CommandFailed(pending.request_id, pending.command, timeout))
                if pending.request_id == self._connect_id:
                    self._phase = SessionPhase.IDLE
            elif _due(pending.next_send_s, now_s) and pending.sends_left > 0:
                if pending.command.repeatable:
                    self._send_attempt(pending, now_s)
                else:
                    events += self._unanswered(pending, now_s)
        if self._rc_streaming:
            if _due(self._rc_set_s + self.config.rc_expiry_s, now_s):
                # Not refreshed: hover, streamed one more expiry time (a Tello flies its
                # last rc on, so one lost hover would leave it flying), then stop.
                self._flight.flown(hover=True)
                if self._rc == _HOVER:
                    self.stop_rc()
                else:
                    self._rc, self._rc_set_s = _HOVER, now_s
                    self._send(self._rc.encode(), now_s)
                    self._rc_sent_s = now_s
            elif _due(self._rc_sent_s + self.config.rc_resend_interval_s, now_s):
                self._rc_dirty = True
            self._send_rc_if_due(now_s)
        if (
            self._phase is SessionPhase.CONNECTED
            and not self.busy
            and _due(self._last_sent_s + self.config.keepalive_interval_s, now_s)
        ):
            self._enqueue(cmds.battery(), now_s)
        self._pump(now_s)
        return self._with_phases(events)

    # -- internals -------------------------------------------------------------------

    def _check_connected(self) -> None:
        if self._phase is SessionPhase.LOST:
            raise LinkLost("the link to the Tello was lost")
        if self._phase is not SessionPhase.CONNECTED:
            raise CommandRejected("the Tello is not connected (send `command` first)")

    def _enqueue(self, command: TelloCommand, now_s: float) -> int:
        request_id = self._next_id
        self._next_id += 1
        self._queue.append(_Pending(request_id, command, self.config.timeout_s(command)))
        self._pump(now_s)
        return request_id

    def _pump(self, now_s: float) -> None:
        if self._inflight is not None or not self._queue or not _due(self._quiet_until_s, now_s):
            return
        pending = self._queue.popleft()
        pending.deadline_s = now_s + pending.timeout_s
        pending.sends_left = self.config.attempts
        pending.sent_height_m = self._flight.height_m
        pending.next_send_s = now_s
        self._inflight = pending
        self._send_attempt(pending, now_s)

    def _unanswered(self, pending: _Pending, now_s: float) -> list[Event]:
        verdict = self._flight.unanswered(pending.command.verb, pending.sent_height_m)
        if verdict is Unanswered.DONE:
            self._inflight = None
            return [CommandDone(pending.request_id, pending.command, Reply(ReplyKind.OK))]
        if verdict is Unanswered.LOST:
            self._send_attempt(pending, now_s)
        else:
            pending.next_send_s += pending.timeout_s / self.config.attempts
        return []

    def _send_attempt(self, pending: _Pending, now_s: float) -> None:
        self._send(pending.command.encode(), now_s)
        pending.sends_left -= 1
        spacing_s = pending.timeout_s / self.config.attempts
        # Spaced from the schedule, not from when the timer fired, so retries do not drift.
        pending.next_send_s = pending.next_send_s + spacing_s if pending.sends_left else math.inf

    def _send(self, datagram: bytes, now_s: float) -> None:
        self._outbox.append(datagram)
        self._last_sent_s = now_s

    def _send_rc_if_due(self, now_s: float) -> None:
        if not self._rc_dirty:
            return
        # The tolerance lets a caller at exactly the capped rate send every value.
        if not _due(self._rc_sent_s + 1.0 / self.config.rc_max_rate_hz, now_s):
            return
        self._send(self._rc.encode(), now_s)
        self._rc_sent_s = now_s
        self._rc_dirty = False

    def _fail_all(self, error: SketchpilotError) -> list[Event]:
        pending = [self._inflight] if self._inflight is not None else []
        pending += list(self._queue)
        self._inflight = None
        self._queue.clear()
        events: list[Event] = [CommandFailed(p.request_id, p.command, error) for p in pending]
        if self._phase is SessionPhase.CONNECTING:
            self._phase = SessionPhase.IDLE
        return events

    def _with_phases(self, events: list[Event]) -> list[Event]:
        """`events`, each take-off or landing outcome followed by its phase change."""
        out: list[Event] = []
        for event in events:
            out.append(event)
            if isinstance(event, CommandDone | CommandFailed):
                error = event.error if isinstance(event, CommandFailed) else None
                change = self._flight.on_outcome(event.command.verb, error)
                if change is not None:
                    out.append(change)
        return out

    def _on_connect_outcome(self, event: Event, now_s: float) -> None:
        self._connect_id = None
        if isinstance(event, CommandDone):
            self._phase = SessionPhase.CONNECTED
            # The state stream starts after `command` succeeds: the link clock starts now.
            self._last_state_s = max(self._last_state_s, now_s)
            owed, self._flight.owed = self._flight.owed, None
            if owed is Verb.EMERGENCY:
                self._send(cmds.emergency().encode(), now_s)
            elif owed is Verb.LAND and self._flight.phase is DroneState.LANDING:
                self._enqueue(cmds.land(), now_s)
        else:
            self._phase = SessionPhase.IDLE
