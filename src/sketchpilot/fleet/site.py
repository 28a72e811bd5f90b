"""The ground station's web server (`serve --fleet`): the fleet list and each drone's page.

Routes (all but /healthz need the access token, as with `serve`):

- `/` the fleet list (`fleet.html`): every drone found, its video, stop, land and
  emergency per drone, and stop all; `/fleet/ws` its WebSocket (the list 4 times a
  second and at once on a change; `fleet_button` messages from the page);
- `/api/fleet` the list as JSON, for scripts;
- `/d/NAME/` the drone's own page, the same page `serve` shows for one drone, with
  `/d/NAME/ws` (relayed to the node), `/d/NAME/video.mjpg` and `/d/NAME/api/state`.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from typing import Any

from aiohttp import WSMsgType, web

from sketchpilot.clock import Clock
from sketchpilot.fleet.ground import FLEET_ACTIONS, GroundStation, PageLink
from sketchpilot.fleet.registry import Link
from sketchpilot.web.app import SECURITY_HEADERS, WS_HARD_LIMIT_BYTES, run_beside, static_dir
from sketchpilot.web.auth import Auth
from sketchpilot.web.messages import EventLevel, EventMsg, encode

log = logging.getLogger(__name__)

LIST_PERIOD_S = 0.25


class _Site:
    def __init__(self, station: GroundStation, clock: Clock) -> None:
        self._station = station
        self._clock = clock

    def _drone_name(self, request: web.Request) -> str:
        name = request.match_info["name"]
        if self._station.drone(name) is None:
            raise web.HTTPNotFound(text=f"no drone named {name!r} in the fleet\n")
        return name

    def _list(self) -> dict[str, Any]:
        return {"type": "fleet", "drones": [e.to_json() for e in self._station.entries()]}

    async def index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(
            static_dir() / "fleet.html", headers={**SECURITY_HEADERS, "Cache-Control": "no-store"}
        )

    async def healthz(self, request: web.Request) -> web.StreamResponse:
        return web.Response(text="ok\n")

    async def api_fleet(self, request: web.Request) -> web.StreamResponse:
        return web.json_response(self._list(), headers={"Cache-Control": "no-store"})

    async def fleet_ws(self, request: web.Request) -> web.StreamResponse:
        ws = web.WebSocketResponse(max_msg_size=WS_HARD_LIMIT_BYTES, heartbeat=10.0)
        await ws.prepare(request)

        async def push() -> None:
            while not ws.closed:
                await ws.send_str(json.dumps(self._list()))
                await self._station.wait_changed(LIST_PERIOD_S)

        pusher = asyncio.create_task(push())
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    error = await self._fleet_message(msg.data)
                    if error is not None:
                        await ws.send_str(
                            json.dumps(
                                {
                                    "type": "event",
                                    "level": "error",
                                    "code": "invalid_message",
                                    "text": error,
                                }
                            )
                        )
        finally:
            pusher.cancel()
            with contextlib.suppress(asyncio.CancelledError, ConnectionResetError):
                await pusher
        return ws

    async def _fleet_message(self, text: str) -> str | None:
        """Act on a fleet_button message; the error text for the page, or None."""
        try:
            message = json.loads(text)
        except json.JSONDecodeError:
            return "Ignored a message that is not JSON."
        if not isinstance(message, dict) or message.get("type") != "fleet_button":
            return "Ignored a message: the fleet list takes fleet_button messages only."
        action, drone = message.get("action"), message.get("drone")
        if action not in FLEET_ACTIONS:
            return f"Ignored a button: the action must be one of {', '.join(FLEET_ACTIONS)}."
        if drone == "*":
            names = [e.name for e in self._station.entries()]
        elif isinstance(drone, str) and self._station.drone(drone) is not None:
            names = [drone]
        else:
            return f"Ignored a button: no drone named {drone!r}."
        await asyncio.gather(*(self._station.press(n, str(action)) for n in names))
        return None

    async def drone_page(self, request: web.Request) -> web.StreamResponse:
        self._drone_name(request)
        return web.FileResponse(
            static_dir() / "index.html", headers={**SECURITY_HEADERS, "Cache-Control": "no-store"}
        )

    async def drone_redirect(self, request: web.Request) -> web.StreamResponse:
        name = self._drone_name(request)
        raise web.HTTPFound(f"/d/{name}/")

    async def drone_state(self, request: web.Request) -> web.StreamResponse:
        drone = self._station.drone(self._drone_name(request))
        assert drone is not None
        if drone.state_text is None:
            raise web.HTTPServiceUnavailable(text="no state from this drone yet\n")
        state = json.loads(drone.state_text)
        state.pop("type", None)
        return web.json_response(state, headers={"Cache-Control": "no-store"})

    async def drone_video(self, request: web.Request) -> web.StreamResponse:
        name = self._drone_name(request)
        with self._station.watch(name) as video:
            return await video.stream(request)

    async def drone_gallery(self, request: web.Request) -> web.StreamResponse:
        """The node's gallery, relayed; its image links point under /d/NAME/."""
        name = self._drone_name(request)
        path = request.path_qs[len(f"/d/{name}") :]
        fetched = await self._station.fetch(name, path)
        body = fetched.body
        if fetched.status == 200 and fetched.content_type.startswith("application/json"):
            body = _under_drone(name, body)
        headers = {"Cache-Control": "no-store"}
        if path.split("?", 1)[0].endswith("/zip"):
            collection = path.split("?", 1)[0].split("/")[-2]
            headers["Content-Disposition"] = f'attachment; filename="{collection}.zip"'
        return web.Response(
            status=fetched.status,
            body=body,
            content_type=fetched.content_type.split(";")[0],
            headers=headers,
        )

    async def drone_ws(self, request: web.Request) -> web.StreamResponse:
        name = self._drone_name(request)
        ws = web.WebSocketResponse(max_msg_size=WS_HARD_LIMIT_BYTES, heartbeat=10.0)
        await ws.prepare(request)
        link = self._station.open_client(name)
        writer = asyncio.create_task(_pump(link, ws))
        watcher = asyncio.create_task(self._watch_link(name, link))
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT and not link.send(msg.data):
                    log.info("dropped a page message of %d bytes for %s", len(msg.data), name)
        finally:
            link.close()
            for task in (writer, watcher):
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        return ws

    async def _watch_link(self, name: str, link: PageLink) -> None:
        """Tell the page when the node stops answering, and when it is back: the page
        itself only sees its own connection to the ground station."""
        lost = False
        while True:
            await asyncio.sleep(LIST_PERIOD_S)
            now_lost = self._station.registry.link(name, self._clock.now_s()) is Link.LOST
            if now_lost != lost:
                lost = now_lost
                event = EventMsg(
                    EventLevel.ERROR if lost else EventLevel.INFO,
                    "link_lost" if lost else "link_back",
                    f"{name} is not answering: its node or its network is down."
                    if lost
                    else f"{name} answers again.",
                )
                with contextlib.suppress(asyncio.QueueFull):
                    link.inbox.put_nowait(encode(event))


def _under_drone(name: str, body: bytes) -> bytes:
    """A collection's JSON with its image links moved under /d/NAME/."""
    try:
        data = json.loads(body)
    except ValueError:
        return body
    if isinstance(data, dict) and isinstance(data.get("samples"), list):
        for sample in data["samples"]:
            image = sample.get("image") if isinstance(sample, dict) else None
            if isinstance(image, str) and image.startswith("/data/"):
                sample["image"] = f"/d/{name}{image}"
    return json.dumps(data).encode()


async def _pump(link: PageLink, ws: web.WebSocketResponse) -> None:
    while not ws.closed:
        text = await link.inbox.get()
        try:
            await ws.send_str(text)
        except ConnectionResetError:
            return


def build_fleet_app(station: GroundStation, auth: Auth, clock: Clock) -> web.Application:
    """The ground station's application; its startup runs `station`."""
    app = web.Application(middlewares=[auth.middleware])
    site = _Site(station, clock)
    app.router.add_get("/", site.index)
    app.router.add_get("/healthz", site.healthz)
    app.router.add_get("/api/fleet", site.api_fleet)
    app.router.add_get("/fleet/ws", site.fleet_ws)
    app.router.add_get("/d/{name}", site.drone_redirect)
    app.router.add_get("/d/{name}/", site.drone_page)
    app.router.add_get("/d/{name}/ws", site.drone_ws)
    app.router.add_get("/d/{name}/video.mjpg", site.drone_video)
    app.router.add_get("/d/{name}/api/state", site.drone_state)
    app.router.add_get("/d/{name}/api/collections", site.drone_gallery)
    app.router.add_get("/d/{name}/api/collections/{tail:.*}", site.drone_gallery)
    app.router.add_get("/d/{name}/data/{tail:.*}", site.drone_gallery)
    app.router.add_static("/static/", static_dir(), append_version=False)
    run_beside(app, [("ground station", station.run)])
    return app
