"""What the page's controls do: strokes, sticks, buttons, targets, orbits, collections
and settings, one handler per client message type.

`Controls` turns one validated message of one client into calls on the station (strokes
and sticks on its arbiter, through the sketch mapping) and keeps what only the page
owns: the speed limit and the target box drawn. The hub's dispatch table calls these
handlers; what they must tell the users goes through the hub (`Page`). A handler that
refuses raises (`PilotBusy`, `CommandRejected`, `InvalidMessage`, ...) and changes
nothing; the hub turns the exception into an event for that client.
"""

from __future__ import annotations

import time
from typing import Protocol

from sketchpilot.command import Command
from sketchpilot.control.arbiter import PilotBusy
from sketchpilot.control.selection import check_selection
from sketchpilot.control.station import Station
from sketchpilot.geometry import BoxPx
from sketchpilot.sketch import Pad, SketchParams, stroke_command
from sketchpilot.web.messages import (
    Action,
    ButtonMsg,
    ClientInfo,
    CollectMsg,
    EventLevel,
    EventMsg,
    InvalidMessage,
    OrbitMsg,
    ServerMessage,
    SettingsMsg,
    StickMsg,
    StrokeMsg,
    StrokePhase,
    TargetMsg,
    Toggle,
)
from sketchpilot.web.session import ClientSession


def collection_name(label: str, when: time.struct_time) -> str:
    """A folder name for a collection of `label` started at `when` (e.g. ball-20260114-093000)."""
    # The collection folder takes ASCII letters and digits only (dataset/store.py).
    stem = "".join(c if c.isascii() and c.isalnum() else "-" for c in label.strip().lower())
    stem = "-".join(part for part in stem.split("-") if part)[:60] or "object"
    return f"{stem}-{time.strftime('%Y%m%d-%H%M%S', when)}"


class Page(Protocol):
    """What the controls may say to the browsers (the hub)."""

    def notice(
        self,
        session: ClientSession,
        level: EventLevel,
        code: str,
        text: str,
        every_s: float = 0.0,
        key: str | None = None,
    ) -> None:
        """An event for one client, at most once per `every_s` per key."""

    def show(self, session: ClientSession) -> None:
        """Send the state to one client now."""

    def broadcast(self, message: ServerMessage) -> None:
        """A message for every client."""

    def changed(self) -> None:
        """Something everyone should see changed: send the state now."""


class Controls:
    """The page's controls over `station`; see the module docstring.

    speed_limit: the initial speed limit, a fraction in [0, 1].
    """

    def __init__(
        self,
        station: Station,
        page: Page,
        *,
        speed_limit: float,
        sketch_params: SketchParams | None = None,
    ) -> None:
        self._station = station
        self._arbiter = station.arbiter
        self._clock = station.clock
        self._page = page
        self._sketch = sketch_params or SketchParams()
        self.speed_limit = speed_limit
        self.target_box_px: BoxPx | None = None

    async def stroke(self, session: ClientSession, message: StrokeMsg) -> None:
        now_s = self._clock.now_s()
        client_id = session.info.client_id
        if message.phase is StrokePhase.END:
            self._arbiter.end_stroke(client_id, message.pad, now_s)
            return
        try:
            command = stroke_command(
                message.pad, message.points[0], message.points[-1], self.speed_limit, self._sketch
            )
        except ValueError as exc:
            raise InvalidMessage(str(exc)) from None
        start = message.phase is StrokePhase.START
        self._arbiter.stroke(client_id, message.pad, command, now_s, start=start)
        telemetry = self._station.drone.last_telemetry
        if start and (telemetry is None or not telemetry.state.airborne):
            self._page.notice(
                session,
                EventLevel.INFO,
                "not_flying",
                "The drone is not flying: press Take off first.",
                every_s=5.0,
            )

    async def stick(self, session: ClientSession, message: StickMsg) -> None:
        """Sticks hold all three pads at once (zero on a pad lets go of it)."""
        now_s = self._clock.now_s()
        client_id = session.info.client_id
        limit = self.speed_limit
        axes = {a: limit * getattr(message, a) for a in ("roll", "pitch", "vz", "yaw_rate")}
        for pad in Pad:
            values = {a: v for a, v in axes.items() if a in pad.axes}
            if all(v == 0.0 for v in values.values()):
                self._arbiter.end_stroke(client_id, pad, now_s)
            else:
                # A stick held through a stop stays dead until it is centred.
                self._arbiter.stick(client_id, pad, Command(**values), now_s)

    def _claim_free(self, session: ClientSession) -> None:
        pilot = self._arbiter.pilot(self._clock.now_s())
        if pilot is not None and pilot != session.info.client_id:
            raise PilotBusy(pilot)

    async def button(self, session: ClientSession, message: ButtonMsg) -> None:
        station, name, action, page = self._station, session.info.name, message.action, self._page
        if action.safety:
            # The station hovers at once, then asks the drone to land or cut its motors;
            # the one who pressed sees it first (everyone else with the broadcast).
            def shown() -> None:
                page.show(session)

            page.changed()
            if action is Action.EMERGENCY:
                await station.emergency(name, held=shown)
            elif action is Action.LAND:
                await station.land(name, held=shown)
            else:
                station.stop(name)
                shown()
            pressed = f"{name} pressed {action.value}."
            page.broadcast(EventMsg(EventLevel.INFO, action.value, pressed))
            return
        self._claim_free(session)
        if action is Action.TAKEOFF:
            await station.takeoff(name)
        elif action is Action.RESET:
            await station.reset(name)
        elif action is Action.GO:
            station.go(name)
        page.changed()

    async def target(self, session: ClientSession, message: TargetMsg) -> None:
        camera = self._station.drone.camera
        # May refuse (CommandRejected): then nothing changes.
        box = check_selection(message.enclosing_box(), camera.width_px, camera.height_px)
        # While stopped the flight remembers the target and waits for Go: a selection
        # never ends a stop, whoever makes it.
        self._station.select_target(box, (camera.width_px, camera.height_px), session.info.name)
        if self._arbiter.stopped:
            self._page.notice(
                session,
                EventLevel.INFO,
                "selected_while_stopped",
                "Target selected. The drone stays stopped: press Go to track it.",
            )
        self.target_box_px = box
        self._page.changed()

    async def orbit(self, session: ClientSession, message: OrbitMsg) -> None:
        if message.action is Toggle.STOP:
            self._station.stop_orbit()
        else:
            self._claim_free(session)
            self._station.start_orbit(message.plan())
        self._page.changed()

    async def collect(self, session: ClientSession, message: CollectMsg) -> None:
        if message.action is Toggle.STOP:
            self._station.stop_collection()
        else:
            assert message.label is not None
            name = message.name or collection_name(message.label, time.localtime())
            try:
                self._station.start_collection(name, message.label)
            except ValueError as exc:
                raise InvalidMessage(str(exc)) from None
            flight = self._station.flight
            if flight is not None and not flight.mode.collecting:
                if self._arbiter.stopped and flight.mode_state.resume is not None:
                    then = "once tracking resumes: press Go (or Take off, on the ground)."
                else:
                    then = "while a target is tracked: draw a box around it on the video."
                self._page.notice(
                    session,
                    EventLevel.INFO,
                    "collect_waits",
                    f"Collecting {name!r}: photos are kept {then}",
                )
        self._page.changed()

    async def settings(self, session: ClientSession, message: SettingsMsg) -> None:
        if message.speed_limit is not None:
            if message.speed_limit > self.speed_limit:
                # Anyone may slow the drone down; only the pilot (or anyone, when nobody
                # pilots) may speed it up.
                self._claim_free(session)
            self.speed_limit = message.speed_limit
        if message.name is not None:
            session.info = ClientInfo(session.info.client_id, message.name)
        self._page.changed()
