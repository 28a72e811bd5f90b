"""`Cockpit`: a scripted person at the web page, on simulated time.

A study's pilot flies through the real web server exactly as a browser does: it opens
the link `sketchpilot serve` prints (which sets the token cookie), opens the WebSocket
`/ws` with the page's `Origin`, and sends the page's JSON messages (`stroke` on the
three pads, `button`, `target`, `orbit`, `collect`, and `stick` for a joystick). It
reads the state the page reads, and it sees the camera: the simulator's projected
object boxes stand in for a person looking at the video.

The person acts on simulated time, every `period_s`. While it thinks and types, time
stands still: `hold` is the gate the study runner puts in front of the simulator's
`advance`, and `tick()` ends each turn with a ping, waiting for the matching pong, so
every message of the turn has been handled by the server before the world moves on.
That makes a run repeatable for a seed, whatever the machine's load.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

import aiohttp

from sketchpilot.clock import Clock
from sketchpilot.errors import LinkLost, SketchpilotError
from sketchpilot.geometry import BoxPx
from sketchpilot.sim.truth import GroundTruth, ObjectTruth
from sketchpilot.sketch import Pad
from sketchpilot.web.messages import (
    Action,
    ButtonMsg,
    ClientMessage,
    CollectMsg,
    OrbitMsg,
    PingMsg,
    StickMsg,
    StrokeMsg,
    StrokePhase,
    TargetMsg,
    encode,
)

# The page resends a held stroke at least this often (see web/messages.py StrokeMsg).
_CENTRE = (0.5, 0.5)
_SYNC_TIMEOUT_S = 30.0


class PilotError(SketchpilotError):
    """The scripted pilot could not use the web page (refused, disconnected)."""


class RunOver(PilotError):
    """The study's run has ended: the pilot stops at the start of its next turn."""


@dataclass(frozen=True, slots=True)
class View:
    """What the person sees at one turn: the page's state and the camera.

    state: the page's state (`/api/state`, as a dict). truth: the
    simulator's ground truth of the newest frame (the objects' boxes in the video).
    """

    time_s: float
    state: dict[str, Any]
    truth: GroundTruth | None
    width_px: int
    height_px: int
    reached: int | None = None  # targets reached, as the study panel shows (None: no panel)

    def finished(self, index: int | None, settled: bool) -> bool:
        """Is target `index` done? The study panel says so when there is one; else the
        person's own judgement (`settled`) decides."""
        if index is None or self.reached is None:
            return settled
        return self.reached > index

    @property
    def drone_state(self) -> str:
        return str(self.state.get("drone_state", "connecting"))

    @property
    def mode(self) -> str:
        return str(self.state.get("mode", "MANUAL"))

    @property
    def pose(self) -> tuple[float, float, float, float] | None:
        """(x_m, y_m, z_m, yaw_rad) from the state's sim_pose (None on a real drone)."""
        pose = self.state.get("sim_pose")
        if not isinstance(pose, dict):
            return None
        return (pose["x_m"], pose["y_m"], pose["z_m"], pose["yaw_rad"])

    @property
    def images(self) -> int:
        collection = self.state.get("collection")
        return int(collection.get("images_kept", 0)) if isinstance(collection, dict) else 0

    def seen(self, name: str, min_side_px: float = 6.0) -> ObjectTruth | None:
        """The named object if it shows in the camera image at least this large."""
        if self.truth is None:
            return None
        try:
            obj = self.truth.object(name)
        except KeyError:
            return None
        box = obj.box_px
        if not obj.visible or box is None or min(box.w, box.h) < min_side_px:
            return None
        return obj

    def offset(self, box: BoxPx) -> tuple[float, float]:
        """The box centre's offset from the image centre, as fractions of its size
        (right and down positive)."""
        return (box.cx - self.width_px / 2) / self.width_px, (
            box.cy - self.height_px / 2
        ) / self.height_px


class Cockpit:
    """The scripted person's browser (see the module docstring).

    link: the page's link with its token. clock: the simulated clock. eyes: the
    simulator's newest ground truth. period_s: how often the person acts.
    """

    def __init__(
        self,
        link: str,
        clock: Clock,
        eyes: Callable[[], GroundTruth | None],
        *,
        period_s: float = 0.1,
    ) -> None:
        if not (math.isfinite(period_s) and 0.02 <= period_s <= 1.0):
            raise ValueError(f"the pilot's period must be 0.02-1 s, got {period_s!r}")
        parts = urlsplit(link)
        if parts.scheme != "http" or not parts.netloc:
            raise ValueError(f"not a sketchpilot link: {link!r}")
        self._link = link
        self._origin = f"{parts.scheme}://{parts.netloc}"
        self._clock = clock
        self._eyes = eyes
        self.period_s = period_s
        self.hold = asyncio.Event()  # set: time may move on
        self.hold.set()
        # Asked at the start of every turn: has the run ended (the runner sets it)?
        self.over: Callable[[], bool] = lambda: False
        self._session: aiohttp.ClientSession | None = None
        self._ws: aiohttp.ClientWebSocketResponse | None = None
        self._reader: asyncio.Task[None] | None = None
        self._state: dict[str, Any] = {}
        self._hello: dict[str, Any] = {}
        self.events: list[dict[str, Any]] = []
        self._pongs: dict[float, asyncio.Future[None]] = {}
        self._pings = 0
        self._held: dict[Pad, tuple[float, float]] = {}
        self._stick: list[float] | None = None
        self._outbox: list[ClientMessage] = []
        self._panel = True  # the page's study panel (GET /api/study), until it is missing
        self._reached: int | None = None

    # --- the link -------------------------------------------------------------------

    async def open(self) -> None:
        """Open the page (its cookie) and the WebSocket, and wait for hello and state.

        Raises:
            PilotError: the server refused the page or the WebSocket.
        """
        jar = aiohttp.CookieJar(unsafe=True)  # the server is an IP address, as in a browser
        self._session = aiohttp.ClientSession(cookie_jar=jar)
        try:
            async with self._session.get(self._link) as page:
                if page.status != 200:
                    raise PilotError(f"the page answered {page.status}")
                await page.read()
            ws_url = self._origin.replace("http://", "ws://", 1) + "/ws"
            self._ws = await self._session.ws_connect(ws_url, origin=self._origin)
        except aiohttp.ClientError as exc:
            await self.close()
            raise PilotError(f"cannot open the page: {exc}") from None
        self._reader = asyncio.create_task(self._read())
        # hello and the first state come at once, without time passing.
        for _ in range(1000):
            if self._hello and self._state:
                return
            await asyncio.sleep(0.001)
        raise PilotError("the server sent no hello and state")

    async def close(self) -> None:
        if self._ws is not None:
            with contextlib.suppress(aiohttp.ClientError, ConnectionError):
                await self._ws.close()
        if self._reader is not None:
            self._reader.cancel()
            with contextlib.suppress(asyncio.CancelledError, PilotError):
                await self._reader
        if self._session is not None:
            await self._session.close()
        self.hold.set()

    async def _read(self) -> None:
        assert self._ws is not None
        async for msg in self._ws:
            if msg.type is not aiohttp.WSMsgType.TEXT:
                continue
            obj = json.loads(msg.data)
            kind = obj.get("type")
            if kind == "state":
                self._state = obj
            elif kind == "hello":
                self._hello = obj
            elif kind == "event":
                self.events.append(obj)
                del self.events[:-200]
                if obj.get("code") in _STROKE_ENDERS:
                    # As the page does: a stop (or a refused move) ends every held
                    # stroke, so the next hold starts a new one; a stick is let go of.
                    self._held.clear()
                    if self._stick is not None:
                        self._stick = None
                        self._outbox.append(_stick_message([0.0, 0.0, 0.0, 0.0]))
            elif kind == "pong":
                waiter = self._pongs.pop(obj["t_ms"], None)
                if waiter is not None and not waiter.done():
                    waiter.set_result(None)
        for waiter in self._pongs.values():
            if not waiter.done():
                waiter.set_exception(PilotError("the server closed the WebSocket"))

    # --- turns ----------------------------------------------------------------------

    def view(self) -> View:
        return View(
            time_s=self._clock.now_s(),
            state=self._state,
            truth=self._eyes(),
            width_px=int(self._hello.get("camera_width_px", 640)),
            height_px=int(self._hello.get("camera_height_px", 360)),
            reached=self._reached,
        )

    async def tick(self) -> View:
        """End this turn (send everything, held strokes refreshed, wait until the server
        has handled it), let `period_s` of simulated time pass, and look again."""
        await self.flush()
        self.hold.set()
        await self._clock.sleep(self.period_s)
        self.hold.clear()
        if self.over():
            raise RunOver("the run is over")  # time stays held for the landing
        await self._read_state()
        return self.view()

    async def _read_state(self) -> None:
        """The state now, from /api/state (the WebSocket's 10 Hz state messages race
        with the person's turn; the page's scripts read the same JSON), and the study
        panel's targets reached (/api/study), as a person glances at both."""
        assert self._session is not None
        try:
            async with self._session.get(f"{self._origin}/api/state") as response:
                if response.status != 200:
                    raise PilotError(f"/api/state answered {response.status}")
                self._state = await response.json()
            if self._panel:
                async with self._session.get(f"{self._origin}/api/study") as response:
                    if response.status == 404:
                        self._panel = False  # no study panel on this server
                    elif response.status == 200:
                        study = await response.json()
                        self._reached = sum(t["reached_s"] is not None for t in study["targets"])
        except aiohttp.ClientError as exc:
            raise PilotError(f"cannot read the state: {exc}") from None

    async def flush(self) -> None:
        """Send this turn's messages (held strokes refreshed), then wait for the pong
        that says the server has handled them and everything it sent has arrived."""
        ws = self._ws
        if ws is None or ws.closed:
            raise PilotError("the WebSocket is closed")
        if self._stick is not None and not any(isinstance(m, StickMsg) for m in self._outbox):
            self._outbox.append(_stick_message(self._stick))
        for pad, end in self._held.items():
            message = _stroke(pad, StrokePhase.MOVE, end)
            started = _stroke(pad, StrokePhase.START, end)
            if message not in self._outbox and started not in self._outbox:
                self._outbox.append(message)
        self._pings += 1
        t_ms = float(self._pings)
        waiter: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        self._pongs[t_ms] = waiter
        self._outbox.append(PingMsg(t_ms))
        outbox, self._outbox = self._outbox, []
        try:
            for queued in outbox:
                await ws.send_str(encode(queued))
            await asyncio.wait_for(waiter, _SYNC_TIMEOUT_S)
        except (aiohttp.ClientError, ConnectionError, TimeoutError) as exc:
            raise PilotError(f"the web page lost the server: {exc!r}") from None
        except LinkLost as exc:
            raise PilotError(str(exc)) from None

    # --- the page's controls ----------------------------------------------------------

    def button(self, action: str) -> None:
        """Press a button: "takeoff", "land", "stop", "go", "emergency" or "reset"."""
        self._outbox.append(ButtonMsg(Action(action)))

    def select(self, box: BoxPx) -> None:
        """Draw a box on the camera view (pixels)."""
        self._outbox.append(TargetMsg(box_px=box))

    def orbit(self, action: str, **fields: object) -> None:
        """The page's orbit request; fields as `OrbitMsg`'s (checked as the server does).

        Raises:
            InvalidMessage: a field the page could not send.
        """
        self._outbox.append(OrbitMsg.from_json({"action": action, **fields}))

    def collect(self, action: str, **fields: object) -> None:
        """The page's collect request; fields as `CollectMsg`'s.

        Raises:
            InvalidMessage: a field the page could not send.
        """
        self._outbox.append(CollectMsg.from_json({"action": action, **fields}))

    def sticks(self, roll: float, pitch: float, vz: float, yaw_rate: float) -> None:
        """Hold the sticks (a `stick` message, resent every turn): each axis in [-1, 1]
        with `Command`'s signs; all zeros lets go."""
        axes = [min(1.0, max(-1.0, float(v))) for v in (roll, pitch, vz, yaw_rate)]
        self._stick = None if all(v == 0.0 for v in axes) else axes
        self._outbox.append(_stick_message(axes))

    def translate(self, forward: float, right: float) -> None:
        """Hold a stroke on the movement pad: its direction (forward = up the pad) and
        length (fraction of the pad; the server snaps it to 8 directions)."""
        self._hold(Pad.TRANSLATE, (_CENTRE[0] + right, _CENTRE[1] - forward))

    def turn(self, right: float) -> None:
        """Hold a stroke on the turn pad: right > 0 turns right, its size the speed."""
        self._hold(Pad.YAW, (_CENTRE[0] + right, _CENTRE[1]))

    def climb(self, up: float) -> None:
        """Hold a stroke on the altitude pad: up > 0 climbs."""
        self._hold(Pad.ALTITUDE, (_CENTRE[0], _CENTRE[1] - up))

    def release(self, *pads: Pad) -> None:
        """Lift the finger from these pads (all of them, and the sticks, when none is
        named)."""
        if not pads and self._stick is not None:
            self.sticks(0.0, 0.0, 0.0, 0.0)
        for pad in pads or tuple(self._held):
            if self._held.pop(pad, None) is not None:
                self._outbox.append(StrokeMsg(pad, StrokePhase.END, ()))

    def _hold(self, pad: Pad, end: tuple[float, float]) -> None:
        end = (_clip(end[0]), _clip(end[1]))
        if pad not in self._held:
            self._outbox.append(_stroke(pad, StrokePhase.START, end))
        self._held[pad] = end


# Events after which the server has ended the held strokes (web/static/js/main.js).
_STROKE_ENDERS = frozenset({"stop", "land", "emergency", "stroke_closed"})


def _clip(value: float) -> float:
    return min(2.0, max(-1.0, value))


def _stroke(pad: Pad, phase: StrokePhase, end: tuple[float, float]) -> StrokeMsg:
    return StrokeMsg(pad, phase, (_CENTRE, end))


def _stick_message(axes: list[float]) -> StickMsg:
    roll, pitch, vz, yaw_rate = axes
    return StickMsg(roll, pitch, vz, yaw_rate)
