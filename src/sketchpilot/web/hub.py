"""The hub: every connected browser, the flood policy, and the dispatch of messages.

One `ClientSession` per WebSocket. Its messages are rate-limited (a token bucket; stop,
land and emergency get through even when the bucket is empty, and a client far over its
budget for long is flooding), parsed and validated (`messages.parse_client_message`),
and dispatched through a table from message type to handler: the page's controls
(`controls.py`: strokes, sticks, buttons, targets, orbits, collections, settings) act on
the `Station`. Anything wrong comes back to that client as an `event` message and
changes nothing. The state (`state.py`) goes to every client `state_rate_hz` times a
second and at once on every change (a button, a new pilot, a client joining or leaving,
a drone state change); the drone's own notices (`notices.py`) go to everyone.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import logging
import math
import secrets
from collections import deque
from collections.abc import Awaitable, Callable
from typing import Any

from sketchpilot.control.arbiter import PilotBusy, StrokeClosed
from sketchpilot.control.station import Station
from sketchpilot.errors import CommandRejected, LinkLost, SketchpilotError
from sketchpilot.events import Event, FlightNotice, Tracked
from sketchpilot.geometry import BoxPx
from sketchpilot.sketch import SketchParams
from sketchpilot.web.controls import Controls
from sketchpilot.web.link import LinkNotices
from sketchpilot.web.messages import (
    ButtonMsg,
    ClientInfo,
    ClientMessage,
    CollectMsg,
    EventLevel,
    EventMsg,
    HelloMsg,
    InvalidMessage,
    OrbitMsg,
    OverlayMsg,
    PingMsg,
    PongMsg,
    ServerMessage,
    SettingsMsg,
    StateMsg,
    StickMsg,
    StrokeMsg,
    StrokePhase,
    TargetMsg,
    encode,
    parse_client_message,
)
from sketchpilot.web.notices import DroneNotices
from sketchpilot.web.session import FLOOD_WINDOW_S, ClientSession, HubParams, QuietLog, TokenBucket
from sketchpilot.web.state import state_message
from sketchpilot.web.video import MjpegBroadcaster

log = logging.getLogger(__name__)

# The messages a front end's rule may refuse (never the safety buttons, never a ping).
_RULED = (StrokeMsg, StickMsg, TargetMsg, OrbitMsg)

BROADCAST_GROUP = 16  # the periodic state goes to this many clients at a time

# A handler of one client message type (its argument is that type).
_Handler = Callable[[ClientSession, Any], Awaitable[None]]


class Hub:
    """Clients, flood policy and message dispatch; see the module docstring."""

    def __init__(
        self,
        station: Station,
        video: MjpegBroadcaster,
        *,
        params: HubParams | None = None,
        sketch_params: SketchParams | None = None,
        refusal: Callable[[str], str | None] | None = None,
    ) -> None:
        self._station = station
        self._drone = station.drone
        # A front end's rule for the page's controls (a study condition): given a
        # message's type, why it is refused now, or None. Safety buttons never ask it.
        self._refusal = refusal
        self._arbiter = station.arbiter
        self._loop = station.loop
        self._clock = station.clock
        self._video = video
        self._params = params or HubParams()
        self._sessions: dict[str, ClientSession] = {}
        self._guest_numbers = itertools.count(1)
        self._dirty = asyncio.Event()
        self._controls = Controls(
            station, self, speed_limit=self._params.speed_limit, sketch_params=sketch_params
        )
        controls = self._controls
        # The dispatch: each client message type to its handler.
        self._handlers: dict[type[ClientMessage], _Handler] = {
            StrokeMsg: controls.stroke,
            StickMsg: controls.stick,
            ButtonMsg: controls.button,
            TargetMsg: controls.target,
            OrbitMsg: controls.orbit,
            CollectMsg: controls.collect,
            SettingsMsg: controls.settings,
            PingMsg: self._ping,
        }
        self._last_pilot: str | None = None
        self._drone_notices = DroneNotices(self._params.low_battery_pct)
        # Invalid messages are logged once a minute per client address, at most.
        self._invalid_log = QuietLog(60.0)
        self._links = LinkNotices(station.drone)

    @property
    def params(self) -> HubParams:
        return self._params

    @property
    def sessions(self) -> tuple[ClientSession, ...]:
        return tuple(self._sessions.values())

    @property
    def speed_limit(self) -> float:
        """The page's speed limit now, a fraction in [0, 1]."""
        return self._controls.speed_limit

    @property
    def target_box_px(self) -> BoxPx | None:
        """The newest target selection drawn on the page (None before one)."""
        return self._controls.target_box_px

    # --- clients ----------------------------------------------------------------------

    def connect(self, peer: str = "") -> ClientSession:
        """Register a new browser (from address `peer`); it is sent `hello` and the state."""
        client_id = secrets.token_hex(4)
        session = ClientSession(
            info=ClientInfo(client_id, f"Guest {next(self._guest_numbers)}"),
            bucket=TokenBucket(self._params.rate_per_s, self._params.burst),
            outbox=deque(maxlen=self._params.outbox),
            peer=peer,
        )
        self._sessions[client_id] = session
        camera = self._drone.camera
        session.send(
            HelloMsg(
                you=session.info,
                camera_width_px=camera.width_px,
                camera_height_px=camera.height_px,
                camera_fps=camera.fps,
                dead_man_ms=1000.0 * self._arbiter.params.dead_man_s,
                lease_ms=1000.0 * self._arbiter.params.lease_s,
            )
        )
        session.send(self.state())
        self.changed()
        return session

    def disconnect(self, session: ClientSession) -> None:
        """The browser went away: its strokes end now (the drone hovers) and its lease ends."""
        session.close()
        self._sessions.pop(session.info.client_id, None)
        self._arbiter.drop_client(session.info.client_id)
        self.changed()

    def changed(self) -> None:
        """Something everyone should see changed: send the state now."""
        self._dirty.set()

    def announce(self, level: EventLevel, code: str, text: str) -> None:
        """An event for every browser (for example a mode change of the assist)."""
        word = "".join(c if c.isalnum() else "_" for c in code) or "notice"
        self.broadcast(EventMsg(level, word, text))
        self.changed()

    def hear(self, event: Event) -> None:
        """The station's events: the flight's notices and each tracked frame's box (the
        overlay) go to every browser."""
        if isinstance(event, FlightNotice):
            self.announce(EventLevel.INFO, event.code.value, event.text)
        elif isinstance(event, Tracked):
            r = event.result
            self.broadcast(OverlayMsg(event.frame.frame_id, r.box_px, r.psr, r.ok, r.held))

    def show(self, session: ClientSession) -> None:
        """Send the state to one client now (ahead of the next broadcast)."""
        session.send(self.state())

    def broadcast(self, message: ServerMessage) -> None:
        text = encode(message)  # once, not once per client
        for session in self._sessions.values():
            session.send_text(text)

    def notice(
        self,
        session: ClientSession,
        level: EventLevel,
        code: str,
        text: str,
        every_s: float = 0.0,
        key: str | None = None,
    ) -> None:
        """Send an event, at most once per `every_s` per key (for floods and held strokes)."""
        now_s = self._clock.now_s()
        key = key or code
        last_s = session.last_notice_s.get(key, -math.inf)
        if now_s - last_s >= every_s:
            session.last_notice_s[key] = now_s
            session.send(EventMsg(level, code, text))

    # --- messages ---------------------------------------------------------------------

    async def handle_text(self, session: ClientSession, text: str | bytes) -> bool:
        """Validate and act on one message from `session`; problems go back as events.

        Returns False when the message was dropped for being over the client's budget:
        the caller should then slow down its reading of that client, and disconnect it
        once `session.flooding` (see app.py).
        """
        now_s = self._clock.now_s()
        # Over budget: only a small safety button is still looked at.
        if not session.bucket.take(now_s) and (len(text) > 256 or not self._is_safety_button(text)):
            if now_s - session.drops_since_s > FLOOD_WINDOW_S:
                session.drops_since_s, session.drops = now_s, 0
            session.drops += 1
            if session.drops > self._params.flood_drops:
                session.flooding = True
            self.notice(
                session,
                EventLevel.WARNING,
                "rate_limited",
                "Too many messages: some were ignored.",
                every_s=1.0,
            )
            return False
        try:
            message = parse_client_message(text)
        except InvalidMessage as exc:
            self._invalid(session, exc)
            return True
        try:
            await self._dispatch(session, message)
        except PilotBusy as exc:
            pilot = self._sessions.get(exc.pilot_id)
            name = pilot.info.name if pilot else "another user"
            self.notice(
                session,
                EventLevel.WARNING,
                "pilot_busy",
                f"{name} is piloting: wait until they stop sketching.",
                every_s=1.0,
                key=f"pilot_busy:{type(message).__name__}",
            )
        except StrokeClosed as exc:  # a held stroke is resent 10 times a second: say it once
            key = f"stroke_closed:{exc.pad.value}"
            self.notice(session, EventLevel.ERROR, "stroke_closed", str(exc), 1.0, key)
        except CommandRejected as exc:
            self.notice(session, EventLevel.ERROR, "rejected", str(exc))
        except InvalidMessage as exc:
            self._invalid(session, exc)
        except LinkLost as exc:
            self.notice(
                session, EventLevel.ERROR, "link_lost", f"The drone is not answering: {exc}"
            )
        except SketchpilotError as exc:
            self.notice(session, EventLevel.ERROR, "failed", str(exc))
        except Exception:
            # A bug below (a driver, the assist) must not cost the user the connection.
            log.exception("handling a %s message failed", type(message).__name__)
            self.notice(
                session,
                EventLevel.ERROR,
                "internal_error",
                f"sketchpilot failed to handle that {message.TYPE} request; see the server log.",
            )
        self._check_pilot()
        return True

    def _invalid(self, session: ClientSession, exc: InvalidMessage) -> None:
        """Tell the client; log one line per client address a minute, whatever it sends."""
        self.notice(session, EventLevel.ERROR, "invalid_message", f"Ignored a message: {exc}")
        peer = session.peer or session.info.client_id
        if not self._invalid_log.allows(peer, self._clock.now_s()):
            return
        log.warning(
            "ignored an invalid message from %s at %s (not logged again for %g s): %.200s",
            session.info.name,
            peer or "?",
            self._invalid_log.every_s,
            exc,
        )

    @staticmethod
    def _is_safety_button(text: str | bytes) -> bool:
        try:
            message = parse_client_message(text)
        except InvalidMessage:
            return False
        return isinstance(message, ButtonMsg) and message.action.safety

    def _check_pilot(self) -> None:
        pilot = self._arbiter.pilot(self._clock.now_s())
        if pilot != self._last_pilot:
            self._last_pilot = pilot
            session = self._sessions.get(pilot) if pilot is not None else None
            self._station.pilot_changed(session.info.name if session is not None else "")
            self.changed()

    async def _dispatch(self, session: ClientSession, message: ClientMessage) -> None:
        if self._refusal is not None and isinstance(message, _RULED):
            why = self._refusal(message.TYPE)
            ending = isinstance(message, StrokeMsg) and message.phase is StrokePhase.END
            if why is not None and not ending:
                self.notice(session, EventLevel.ERROR, "refused", f"Refused: {why}.", 1.0)
                return
        await self._handlers[type(message)](session, message)

    async def _ping(self, session: ClientSession, message: PingMsg) -> None:
        session.send(PongMsg(message.t_ms))

    # --- state ------------------------------------------------------------------------

    def state(self) -> StateMsg:
        """The shared state now."""
        return state_message(
            self._station,
            self._video,
            {client_id: s.info for client_id, s in self._sessions.items()},
            speed_limit=self.speed_limit,
            target_box_px=self.target_box_px,
            link_warning=self._drone_notices.link_warning or self._links.warning,
        )

    async def run(self) -> None:
        """Send the state periodically and on change; watch the telemetry."""
        async with asyncio.TaskGroup() as group:
            group.create_task(self._state_ticker())
            group.create_task(self._watch_telemetry())

    async def _state_ticker(self) -> None:
        period_s = 1.0 / self._params.state_rate_hz
        while True:
            sleeper = asyncio.ensure_future(self._clock.sleep(period_s))
            dirty = asyncio.ensure_future(self._dirty.wait())
            try:
                await asyncio.wait({sleeper, dirty}, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for task in (sleeper, dirty):
                    task.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await task
            self._dirty.clear()
            self._check_pilot()
            if (notice := self._links.check()) is not None:
                self.broadcast(notice)
            self._dirty.clear()
            # In groups: each client woken is a task step; 200 at once delay the loop.
            text = encode(self.state())
            for k, session in enumerate(list(self._sessions.values()), 1):
                session.send_text(text)
                if k % BROADCAST_GROUP == 0:
                    await asyncio.sleep(0)

    async def _watch_telemetry(self) -> None:
        notices = self._drone_notices
        try:
            async for telemetry in self._drone.telemetry():
                heard = notices.on_telemetry(telemetry)
                for notice in heard.notices:
                    self.broadcast(notice)
                if heard.notices or heard.state_changed:
                    self.changed()
        except LinkLost as exc:
            self.broadcast(notices.on_link_lost(str(exc)))
            self.changed()
