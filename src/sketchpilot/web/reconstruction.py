"""The page's "Build 3D model": a reconstruction run as a child process, and its files.

Structure from motion takes minutes of CPU; run in the server's process it would hold
the interpreter from the 100 Hz loop (pycolmap's work is native, but its Python callbacks
and the GIL are not free). So the job is ``sketchpilot dataset reconstruct DIR
--progress json`` in a child process at a lower priority, and the server only reads its
JSON progress lines from a pipe. One build at a time, for the whole server.

Routes (behind the access token like every other):

- `POST /api/collections/{name}/reconstruction`: start building (409 while one runs).
- `GET /api/collections/{name}/reconstruction`: `{"state": "none" | "running" | "done" |
  "failed", "stage", "done", "total", "message", "report"}`; report is report.json.
- `GET /api/collections/{name}/reconstruction/preview.png`: the figure.
- `GET /api/collections/{name}/reconstruction/zip`: the reconstruction folder and the
  photos it refers to, as ``<name>/reconstruction/...`` and ``<name>/images/...`` (so
  transforms.json's ``../images/`` paths hold in the unzipped folder).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aiohttp import web

from sketchpilot.dataset.reconstruct_layout import PREVIEW_FILE, RECONSTRUCTION_DIR, REPORT_FILE
from sketchpilot.dataset.store import IMAGES_DIR
from sketchpilot.web.download import send_zip

log = logging.getLogger(__name__)

_NICE = 10


@dataclass
class _Job:
    name: str
    state: str = "running"
    stage: str = "check"
    done: int = 0
    total: int = 1
    message: str = ""
    lines: list[str] = field(default_factory=list)


class ReconstructionJobs:
    """Runs at most one reconstruction child at a time and remembers each collection's
    last outcome. `threads`: COLMAP threads for the child (one core is left to the loop
    by default)."""

    def __init__(self, threads: int | None = None) -> None:
        self._threads = threads if threads is not None else max(1, (os.cpu_count() or 2) - 1)
        self._jobs: dict[str, _Job] = {}
        self._running: asyncio.Task[None] | None = None
        self._process: asyncio.subprocess.Process | None = None

    def add_routes(self, app: web.Application, directory_of: Any) -> None:
        """directory_of(name) -> the collection's folder (raising HTTP errors)."""
        self._directory_of = directory_of
        base = "/api/collections/{name}/reconstruction"
        app.router.add_post(base, self.start)
        app.router.add_get(base, self.status)
        app.router.add_get(f"{base}/preview.png", self.preview)
        app.router.add_get(f"{base}/zip", self.archive)
        app.on_cleanup.append(self._stop)

    async def start(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        directory: Path = self._directory_of(name)
        if self._running is not None and not self._running.done():
            running = next((j.name for j in self._jobs.values() if j.state == "running"), "?")
            raise web.HTTPConflict(
                text=f"a 3D model of {running!r} is being built: wait for it to finish\n"
            )
        job = _Job(name)
        self._jobs[name] = job
        self._running = asyncio.create_task(self._run(job, directory))
        return web.json_response(self._status_json(job, directory), status=202)

    async def _run(self, job: _Job, directory: Path) -> None:
        argv = [sys.executable, "-m", "sketchpilot.dataset.reconstruct_cli", str(directory)]
        argv += ["--progress", "json", "--threads", str(self._threads)]
        try:
            process = await asyncio.create_subprocess_exec(
                *argv, stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE
            )
        except OSError as exc:
            job.state, job.message = "failed", f"could not start the reconstruction: {exc}"
            return
        self._process = process
        with contextlib.suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, process.pid, _NICE)  # the flight loop first
        assert process.stderr is not None
        async for raw in process.stderr:
            self._on_line(job, raw.decode(errors="replace").rstrip())
        code = await process.wait()
        self._process = None
        if code == 0:
            job.state, job.message = "done", ""
        else:
            job.state = "failed"
            # The CLI's last line says why ("sketchpilot dataset: ... has 3 photos ...").
            reason = next((x for x in reversed(job.lines) if x.startswith("sketchpilot")), "")
            job.message = reason.partition(": ")[2] or f"the reconstruction stopped ({code})"

    def _on_line(self, job: _Job, line: str) -> None:
        if line.startswith("{"):
            try:
                value = json.loads(line)
                job.stage, job.done, job.total = value["stage"], value["done"], value["total"]
                return
            except (ValueError, KeyError, TypeError):
                pass
        job.lines = [*job.lines[-19:], line]  # COLMAP's log and the CLI's message

    async def status(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        directory = self._directory_of(name)
        job = self._jobs.get(name)
        body = await asyncio.to_thread(self._status_json, job, directory)
        return web.json_response(body, headers={"Cache-Control": "no-store"})

    def _status_json(self, job: _Job | None, directory: Path) -> dict[str, Any]:
        report = None
        with contextlib.suppress(OSError, ValueError):
            report = json.loads((directory / RECONSTRUCTION_DIR / REPORT_FILE).read_text())
        if job is None:
            state = "done" if report is not None else "none"
            return {"state": state, "stage": None, "done": 0, "total": 0, "message": "",
                    "report": report}  # fmt: skip
        return {
            "state": job.state,
            "stage": job.stage,
            "done": job.done,
            "total": job.total,
            "message": job.message,
            "report": report if job.state != "running" else None,
        }

    async def preview(self, request: web.Request) -> web.StreamResponse:
        directory = self._directory_of(request.match_info["name"])
        path = directory / RECONSTRUCTION_DIR / PREVIEW_FILE
        if not path.is_file():
            raise web.HTTPNotFound(text="no 3D model has been built for this collection\n")
        return web.FileResponse(path, headers={"Cache-Control": "no-store"})

    async def archive(self, request: web.Request) -> web.StreamResponse:
        name = request.match_info["name"]
        directory = self._directory_of(name)
        if not (directory / RECONSTRUCTION_DIR / REPORT_FILE).is_file():
            raise web.HTTPNotFound(text="no 3D model has been built for this collection\n")
        try:
            return await send_zip(
                request, f"{name}-3d.zip", lambda path: write_reconstruction_zip(directory, path)
            )
        except (OSError, ValueError) as exc:
            raise web.HTTPConflict(text=f"cannot zip the 3D model: {exc}\n") from None

    async def _stop(self, app: web.Application) -> None:
        process = self._process
        if process is not None and process.returncode is None:
            process.terminate()
            with contextlib.suppress(ProcessLookupError):
                await process.wait()


def write_reconstruction_zip(directory: Path, out: Path) -> int:
    """Zip DIR/reconstruction/ and the photos transforms.json names; returns file count.

    Raises:
        OSError: a file cannot be read or the zip written.
    """
    root = directory.resolve().name
    recon = directory / RECONSTRUCTION_DIR
    transforms = json.loads((recon / "transforms.json").read_text())
    count = 0
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(recon.rglob("*")):
            if path.is_file():
                archive.write(path, f"{root}/{RECONSTRUCTION_DIR}/{path.relative_to(recon)}")
                count += 1
        for frame in transforms["frames"]:
            image = Path(frame["file_path"]).name
            archive.write(
                directory / IMAGES_DIR / image,
                f"{root}/{IMAGES_DIR}/{image}",
                compress_type=zipfile.ZIP_STORED,  # JPEGs do not shrink
            )
            count += 1
    return count
