"""Zip downloads built in a temporary file off the event loop, then streamed.

A collection or its 3D model can be large: the zip is written by a worker thread into a
temporary file, sent in chunks (read in the worker too), and removed. A download the
user cancels (the page closed, the browser's cancel) is logged, not raised.
"""

from __future__ import annotations

import asyncio
import logging
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from aiohttp import web

log = logging.getLogger(__name__)

ZIP_CHUNK_BYTES = 256 * 1024


async def send_zip(
    request: web.Request, filename: str, write: Callable[[Path], object]
) -> web.StreamResponse:
    """Run `write(path)` in a thread to build the zip, then send it as `filename`.

    Exceptions from `write` propagate (the caller maps them to an HTTP error); HEAD
    gets the headers and the size only.
    """
    fd, tmp = tempfile.mkstemp(prefix="sketchpilot-", suffix=".zip")
    os.close(fd)
    try:
        await asyncio.to_thread(write, Path(tmp))
        response = web.StreamResponse(
            headers={
                "Content-Type": "application/zip",
                "Content-Disposition": f'attachment; filename="{filename}"',
                "Cache-Control": "no-store",
            }
        )
        response.content_length = os.path.getsize(tmp)
        await response.prepare(request)
        if request.method == "HEAD":
            return response
        try:
            with open(tmp, "rb") as archive:
                while chunk := await asyncio.to_thread(archive.read, ZIP_CHUNK_BYTES):
                    await response.write(chunk)
            await response.write_eof()
        except ConnectionError:  # aiohttp raises it as "Connection lost", or a reset
            # The user cancelled the download or closed the page: not an error.
            log.info("the download of %s was cancelled by the client", filename)
        return response
    finally:
        os.unlink(tmp)
