"""The collected photos, browsable from the page.

Routes (behind the access token like every other):

- `GET /api/collections`: every collection under the data folder, newest first:
  `[{"name", "images", "labels"}]`.
- `GET /api/collections/{name}`: one collection's samples, newest first (at most
  `limit`, default 60): `{"name", "images", "samples": [{"index", "image", "box_px",
  "psr", "label", "width_px", "height_px", "registered"}]}`; `image` is the URL of the
  JPEG; `registered` whether the photo is in the last 3D model (null: none built).
- `GET /data/{name}/images/{file}`: one JPEG of a collection.
- `GET /api/collections/{name}/zip`: the whole collection as a zip download (its
  images, samples.jsonl and COCO annotations; `sketchpilot dataset zip` writes the same).
- `/api/collections/{name}/reconstruction...`: "Build 3D model" and its files
  (`reconstruction.py`).

Names are checked against the dataset store's own rules before any path is built, so a
request can never reach outside the data folder.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from aiohttp import web

from sketchpilot.dataset.archive import write_zip
from sketchpilot.dataset.reconstruct_layout import RECONSTRUCTION_DIR, read_registration
from sketchpilot.dataset.sample import index_of_image_file
from sketchpilot.dataset.store import (
    IMAGES_DIR,
    SAMPLES_FILE,
    check_collection_name,
    read_collection,
)
from sketchpilot.errors import CollectionError
from sketchpilot.web.download import send_zip
from sketchpilot.web.reconstruction import ReconstructionJobs

MAX_LIMIT = 500


class Gallery:
    """The routes above, over the collections in `data_dir`."""

    def __init__(self, data_dir: Path, jobs: ReconstructionJobs | None = None) -> None:
        self._data_dir = Path(data_dir)
        self._jobs = jobs or ReconstructionJobs()

    def add_routes(self, app: web.Application) -> None:
        app.router.add_get("/api/collections", self.list_collections)
        app.router.add_get("/api/collections/{name}", self.collection)
        app.router.add_get("/api/collections/{name}/zip", self.archive)
        app.router.add_get("/data/{name}/images/{file}", self.image)
        self._jobs.add_routes(app, self._directory)

    def _directory(self, name: str) -> Path:
        try:
            check_collection_name(name)
        except ValueError as exc:
            raise web.HTTPBadRequest(text=f"{exc}\n") from None
        directory = self._data_dir / name
        if not (directory / SAMPLES_FILE).is_file():
            raise web.HTTPNotFound(text=f"no collection named {name!r}\n")
        return directory

    async def list_collections(self, request: web.Request) -> web.StreamResponse:
        # Reading the folders is disk I/O: off the event loop, away from the 100 Hz loop.
        return web.json_response(await asyncio.to_thread(self._list))

    def _list(self) -> list[dict[str, Any]]:
        found: list[tuple[float, dict[str, Any]]] = []
        if self._data_dir.is_dir():
            for directory in self._data_dir.iterdir():
                samples_file = directory / SAMPLES_FILE
                if not samples_file.is_file():
                    continue
                try:
                    collection = read_collection(directory)
                except CollectionError:
                    continue  # a damaged collection is for `sketchpilot dataset` to report
                entry = {
                    "name": directory.name,
                    "images": len(collection.samples),
                    "labels": list(collection.labels),
                }
                found.append((samples_file.stat().st_mtime, entry))
        found.sort(key=lambda item: item[0], reverse=True)
        return [entry for _, entry in found]

    async def collection(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        directory = self._directory(name)
        try:
            limit = int(request.query.get("limit", "60"))
        except ValueError:
            raise web.HTTPBadRequest(text="limit must be a whole number\n") from None
        if not 1 <= limit <= MAX_LIMIT:
            raise web.HTTPBadRequest(text=f"limit must be 1-{MAX_LIMIT}\n")
        try:
            collection = await asyncio.to_thread(read_collection, directory)
        except CollectionError as exc:
            raise web.HTTPConflict(text=f"{exc}\n") from None
        registered = await asyncio.to_thread(read_registration, directory / RECONSTRUCTION_DIR)
        newest = collection.samples[::-1][:limit]
        samples = [
            {
                "index": s.index,
                "image": f"/data/{name}/{s.image_file}",
                "box_px": s.box_px.as_list(),
                "psr": s.psr,
                "label": s.label,
                "width_px": s.width_px,
                "height_px": s.height_px,
                # In the last 3D model (None: no model, or the photo came after it).
                "registered": None if registered is None else registered.get(s.index),
            }
            for s in newest
        ]
        return web.json_response(
            {"name": name, "images": len(collection.samples), "samples": samples},
            headers={"Cache-Control": "no-store"},
        )

    async def image(self, request: web.Request) -> web.StreamResponse:
        directory = self._directory(request.match_info["name"])
        file = request.match_info["file"]
        if index_of_image_file(f"{IMAGES_DIR}/{file}") is None:
            raise web.HTTPNotFound(text="no such image\n")
        path = directory / IMAGES_DIR / file
        if not path.is_file():
            raise web.HTTPNotFound(text="no such image\n")
        # Written once and never changed (dataset/store.py): cacheable for good.
        return web.FileResponse(path, headers={"Cache-Control": "private, max-age=31536000"})

    async def archive(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        directory = self._directory(name)
        # A collection being written is zipped as far as it is listed.
        try:
            return await send_zip(request, f"{name}.zip", lambda path: write_zip(directory, path))
        except CollectionError as exc:
            raise web.HTTPConflict(text=f"{exc}\n") from None
