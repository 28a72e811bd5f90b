"""The node's collected photos, fetched by the ground station's page over the bus.

A node keeps its collections on its own disk (`--data`). `GalleryServer` answers GET
requests for the gallery's paths (`web/gallery.py`: `/api/collections...` and
`/data/NAME/images/FILE`) on the queryable `sketchpilot/@v1/fleet/NAME/http`: the
query's payload is the path (with its query string); the reply is the body, its
encoding the content type; an error is a `reply_err` with JSON `{"status", "text"}`.
The gallery's own handlers answer, behind a web server on this computer's loopback
only, so that the photos look the same through the ground station as from `serve`.

`fetch` is the ground station's side of it.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import aiohttp
import zenoh
from aiohttp import web

from sketchpilot.fleet.keys import DroneKeys
from sketchpilot.web.gallery import Gallery

log = logging.getLogger(__name__)

# A zip of a large collection is big; more than this is refused (download it on the node).
MAX_BODY_BYTES = 64 * 1024 * 1024
FETCH_TIMEOUT_S = 30.0


def gallery_path(path: str) -> bool:
    """True for a path this relay serves (no `..`, printable, under 2 kB)."""
    route = path.split("?", 1)[0]
    return (
        len(path) < 2048
        and path.isprintable()
        and ".." not in path
        and (
            route == "/api/collections"
            or route.startswith("/api/collections/")
            or route.startswith("/data/")
        )
    )


class GalleryServer:
    """The gallery of `data_dir`, answered on `name`'s http queryable (see the module)."""

    def __init__(self, data_dir: Path, session: zenoh.Session, name: str) -> None:
        self._data_dir = data_dir
        self._session = session
        self._key = DroneKeys(name).http

    async def run(self) -> None:
        """Serve until cancelled."""
        app = web.Application()
        Gallery(self._data_dir).add_routes(app)
        runner = web.AppRunner(app, access_log=None)
        await runner.setup()
        site = web.TCPSite(runner, "127.0.0.1", 0)
        await site.start()
        port = int(runner.addresses[0][1])
        loop = asyncio.get_running_loop()
        tasks: set[asyncio.Task[None]] = set()
        async with aiohttp.ClientSession(f"http://127.0.0.1:{port}") as client:

            def spawn(query: zenoh.Query) -> None:
                task = loop.create_task(self._answer(client, query))
                tasks.add(task)
                task.add_done_callback(tasks.discard)

            def on_query(query: zenoh.Query) -> None:
                # Zenoh's thread: hand the query to the event loop and return at once.
                with contextlib.suppress(RuntimeError):
                    loop.call_soon_threadsafe(spawn, query)

            queryable = self._session.declare_queryable(self._key, on_query, complete=True)
            try:
                await asyncio.Event().wait()
            finally:
                with contextlib.suppress(zenoh.ZError):
                    queryable.undeclare()
                for task in tasks:
                    task.cancel()
                await runner.cleanup()

    async def _answer(self, client: aiohttp.ClientSession, query: zenoh.Query) -> None:
        # Leaving the `with` finalises the query: the querier stops waiting.
        with query:
            path = query.payload.to_string() if query.payload is not None else ""
            try:
                await self._reply(client, query, path)
            except (aiohttp.ClientError, zenoh.ZError) as exc:
                log.warning("gallery request %s failed: %s", path, exc)
                with contextlib.suppress(zenoh.ZError):
                    _error(query, 502, str(exc))

    @staticmethod
    async def _reply(client: aiohttp.ClientSession, query: zenoh.Query, path: str) -> None:
        if not gallery_path(path):
            _error(query, 404, "not a gallery path")
            return
        async with client.get(path) as response:
            if (response.content_length or 0) > MAX_BODY_BYTES:
                _error(query, 413, "too big to relay: download it on the drone's computer")
                return
            body = await response.read()
            if response.status != 200:
                _error(query, response.status, body.decode("utf-8", "replace")[:1000])
            else:
                kind = response.headers.get("Content-Type", "application/octet-stream")
                query.reply(query.key_expr, body, encoding=zenoh.Encoding(kind))


def _error(query: zenoh.Query, status: int, text: str) -> None:
    query.reply_err(json.dumps({"status": status, "text": text}))


@dataclass(frozen=True, slots=True)
class Fetched:
    status: int
    content_type: str
    body: bytes


def fetch(session: zenoh.Session, name: str, path: str) -> Fetched:
    """GET `path` from `name`'s gallery (blocking: call it in a worker thread)."""
    if not gallery_path(path):
        return Fetched(404, "text/plain", b"not a gallery path\n")
    replies = session.get(
        DroneKeys(name).http,
        payload=path,
        timeout=FETCH_TIMEOUT_S,
        congestion_control=zenoh.CongestionControl.BLOCK,
    )
    for reply in replies:
        if reply.ok is not None:
            return Fetched(200, str(reply.ok.encoding), reply.ok.payload.to_bytes())
        if reply.err is not None:
            try:
                error = json.loads(reply.err.payload.to_string())
                return Fetched(int(error["status"]), "text/plain", f"{error['text']}\n".encode())
            except (ValueError, KeyError, TypeError):
                return Fetched(502, "text/plain", b"the drone sent a bad answer\n")
    return Fetched(504, "text/plain", b"the drone did not answer\n")
