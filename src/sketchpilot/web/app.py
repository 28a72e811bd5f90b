"""The aiohttp application: routes, and the tasks that run beside them.

Routes (all but /healthz need the access token, see `auth.py`):

- `/` the page; `/static/...` its scripts and styles.
- `/video.mjpg` the live camera as MJPEG (`video.py`).
- `/ws` one WebSocket per browser (`hub.py`, schema in `messages.py`).
- `/api/state` the shared state as JSON, for scripts.
- `/healthz` `ok` while the server runs (no token, no information).

Every GET route answers HEAD with its headers only (aiohttp would run a streaming
handler in full: the video and the zip download check for HEAD themselves).
- `/api/collections...` and `/data/...` the collected photos (`gallery.py`).

`compose` puts them over a `Station` (`control/station.py`); the application's startup
runs the station (its 100 Hz loop and frame pump), the video fan-out and the hub's state
ticker, and its cleanup stops them.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable, Coroutine, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from aiohttp import WSCloseCode, WSMsgType, web

from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.loop import ControlLoop
from sketchpilot.control.station import Station
from sketchpilot.web.auth import Auth
from sketchpilot.web.gallery import Gallery
from sketchpilot.web.hub import Hub
from sketchpilot.web.messages import MAX_MESSAGE_BYTES
from sketchpilot.web.session import ClientSession, HubParams
from sketchpilot.web.video import BOUNDARY, MjpegBroadcaster

log = logging.getLogger(__name__)

HUB_KEY = web.AppKey("hub", Hub)
MJPEG_TYPE = f"multipart/x-mixed-replace; boundary={BOUNDARY}"
# Frames above this are refused by aiohttp itself (the connection closes); between
# MAX_MESSAGE_BYTES and this, the hub answers with an error event and goes on.
WS_HARD_LIMIT_BYTES = 1024 * 1024
SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; style-src 'self'; script-src 'self'; frame-ancestors 'none'",
}


def static_dir() -> Path:
    """The page's files, shipped inside the package."""
    return Path(str(resources.files("sketchpilot.web") / "static"))


class _Routes:
    def __init__(self, hub: Hub, video: MjpegBroadcaster) -> None:
        self._hub = hub
        self._video = video
        self._index = static_dir() / "index.html"

    async def index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(
            self._index, headers={**SECURITY_HEADERS, "Cache-Control": "no-store"}
        )

    async def healthz(self, request: web.Request) -> web.StreamResponse:
        return web.Response(text="ok\n")

    async def api_state(self, request: web.Request) -> web.StreamResponse:
        state = self._hub.state().to_json()
        del state["type"]
        return web.json_response(state, headers={"Cache-Control": "no-store"})

    async def websocket(self, request: web.Request) -> web.StreamResponse:
        ws = web.WebSocketResponse(max_msg_size=WS_HARD_LIMIT_BYTES, heartbeat=10.0)
        await ws.prepare(request)
        session = self._hub.connect(request.remote or "")
        writer = asyncio.create_task(self._pump(session, ws))
        try:
            async for msg in ws:
                if msg.type in (WSMsgType.TEXT, WSMsgType.BINARY):
                    if not await self._hub.handle_text(session, msg.data):
                        if session.flooding:
                            log.warning("disconnecting %s: too many messages", session.info.name)
                            await ws.close(code=WSCloseCode.POLICY_VIOLATION, message=b"flooding")
                            break
                        # Over budget: stop reading this client for a moment. Its unread
                        # frames then fill aiohttp's buffer, which pauses the socket, so
                        # a flood is held back by TCP instead of costing us CPU. (I/O
                        # pacing, not control timing: hence asyncio's own sleep.)
                        await asyncio.sleep(min(1.0 / self._hub.params.rate_per_s, 0.02))
                elif msg.type == WSMsgType.ERROR:
                    log.info("WebSocket of %s failed: %s", session.info.name, ws.exception())
        finally:
            self._hub.disconnect(session)
            writer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await writer
        return ws

    @staticmethod
    async def _pump(session: ClientSession, ws: web.WebSocketResponse) -> None:
        while not session.closed:
            for text in await session.next_batch():
                if ws.closed:
                    return
                try:
                    await ws.send_str(text)
                except ConnectionResetError:
                    return

    async def video(self, request: web.Request) -> web.StreamResponse:
        if request.method == "HEAD":
            # The stream's headers and nothing else: aiohttp would send a streamed body.
            head = web.StreamResponse(
                headers={"Content-Type": MJPEG_TYPE, "Cache-Control": "no-store"}
            )
            await head.prepare(request)
            return head
        return await self._video.stream(request)


def _log_failure(task: asyncio.Task[None]) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.error("the %s task stopped", task.get_name(), exc_info=task.exception())


# A task the application runs from its start-up to its clean-up: (name, coroutine function).
Background = tuple[str, Callable[[], Coroutine[Any, Any, None]]]


def run_beside(
    app: web.Application,
    runs: Sequence[Background],
    *,
    before_stop: Callable[[], None] | None = None,
) -> None:
    """Run each of `runs` from `app`'s start-up (a failure is logged) and cancel them
    at its clean-up, after `before_stop` (if given) has been called."""
    tasks: list[asyncio.Task[None]] = []

    async def start(app: web.Application) -> None:
        for name, run in runs:
            task = asyncio.create_task(run(), name=name)
            task.add_done_callback(_log_failure)
            tasks.append(task)

    async def stop(app: web.Application) -> None:
        if before_stop is not None:
            before_stop()
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task

    app.on_startup.append(start)
    app.on_cleanup.append(stop)


def build_app(
    hub: Hub,
    video: MjpegBroadcaster,
    run_station: Callable[[], Coroutine[Any, Any, None]],
    auth: Auth,
    background: Sequence[Background] = (),
    data_dir: Path | None = None,
) -> web.Application:
    """The application; its startup runs the station, `video`, `hub` and each `background`
    (name, coroutine function) pair; its cleanup stops them. With `data_dir`, the
    collected photos there are served too (`gallery.py`).
    """
    app = web.Application(middlewares=[auth.middleware], client_max_size=MAX_MESSAGE_BYTES)
    app[HUB_KEY] = hub
    routes = _Routes(hub, video)
    app.router.add_get("/", routes.index)
    app.router.add_get("/healthz", routes.healthz)
    app.router.add_get("/api/state", routes.api_state)
    app.router.add_get("/ws", routes.websocket)
    app.router.add_get("/video.mjpg", routes.video)
    app.router.add_static("/static/", static_dir(), append_version=False)
    if data_dir is not None:
        Gallery(data_dir).add_routes(app)

    def close_sessions() -> None:
        for session in hub.sessions:
            session.close()

    runs = (("station", run_station), ("video", video.run), ("hub", hub.run), *background)
    run_beside(app, runs, before_stop=close_sessions)
    return app


@dataclass(frozen=True, slots=True)
class WebStation:
    """The page over a station: its video fan-out, hub and application."""

    station: Station
    video: MjpegBroadcaster
    hub: Hub
    app: web.Application

    @property
    def arbiter(self) -> Arbiter:
        return self.station.arbiter

    @property
    def loop(self) -> ControlLoop:
        return self.station.loop


def compose(
    station: Station,
    auth: Auth,
    *,
    params: HubParams | None = None,
    background: Sequence[Background] = (),
    data_dir: Path | None = None,
    refusal: Callable[[str], str | None] | None = None,
) -> WebStation:
    """The web page over `station`: the video fan-out, the hub and the application,
    whose start-up runs the station (its loop and frames) and `background`.

    refusal: a front end's rule for the page's controls (see `Hub`)."""
    video = MjpegBroadcaster(station.drone, station.clock)
    hub = Hub(station, video, params=params, refusal=refusal)
    app = build_app(hub, video, station.run, auth, background, data_dir)
    return WebStation(station, video, hub, app)
