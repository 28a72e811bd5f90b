"""`sketchpilot serve --study` on the paced simulator in a thread, for the page tests."""

from __future__ import annotations

import asyncio
import contextlib
import io
import threading
from collections.abc import Iterator
from pathlib import Path

from sketchpilot.clock import WallClock
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.studies.cli import quick_config
from sketchpilot.studies.hookup import hook_up_study
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve


@contextlib.contextmanager
def study_server(study: str, data_dir: Path, token: str) -> Iterator[str]:
    """Serve `study` (a name or a file) with its desk; yields the page's link."""
    loop = asyncio.new_event_loop()
    ready = threading.Event()
    found: list[str] = []
    task: list[asyncio.Task[int]] = []

    def run() -> None:
        asyncio.set_event_loop(loop)
        clock = WallClock()
        drone = SimDrone(quick_config(), clock=clock, paced=True)
        hookup = hook_up_study(study, drone, clock, data_dir)
        options = ServeOptions("127.0.0.1", 0, Auth(token), 0.5, data_dir)

        def on_ready(link: str) -> None:
            found.append(link)
            ready.set()

        task.append(loop.create_task(serve(
            DroneHandle(drone), options, clock, out=io.StringIO(),
            on_ready=on_ready, flight_logger=hookup.flight_logger, tasks=hookup.tasks,
            routes=hookup.routes, posts=hookup.posts, refusal=hookup.refusal,
        )))  # fmt: skip
        try:
            loop.run_until_complete(task[0])
        except BaseException:  # cancelled at the end of the test
            pass
        finally:
            ready.set()
            loop.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(90) and found, "the server did not start"
    try:
        yield found[0]
    finally:
        loop.call_soon_threadsafe(task[0].cancel)
        thread.join(30)
