"""`serve --drone ardrone` on a free port, pointed at an AR.Drone port base, with a
WebSocket and an HTTP session on it (for the web tests of this folder); the page's
helpers are `page_rig`'s."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from pathlib import Path

from page_rig import (
    TOKEN,
    Page,
    end_stroke,
    flying,
    forward_m,
    next_message,
    pose_of,
    serve_page,
    sketch_forward,
)
from sketchpilot.cli import build_parser
from sketchpilot.clock import Clock
from sketchpilot.drone.factory import build_drone

__all__ = [
    "TOKEN",
    "Page",
    "end_stroke",
    "flying",
    "forward_m",
    "next_message",
    "pose_of",
    "served",
    "sketch_forward",
]


@contextlib.asynccontextmanager
async def served(port_base: int, clock: Clock, data_dir: Path) -> AsyncIterator[Page]:
    args = build_parser().parse_args(
        [
            "serve",
            "--drone",
            "ardrone",
            "--ardrone-host",
            "127.0.0.1",
            "--ardrone-port-base",
            str(port_base),
        ]
    )
    async with serve_page(build_drone(args, clock), clock, data_dir) as page:
        yield page
