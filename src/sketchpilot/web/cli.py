"""`sketchpilot serve`: the drone, the 100 Hz command loop and the web interface."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import ipaddress
import logging
import os
import socket
import sys
from collections.abc import Awaitable, Callable, Coroutine, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from aiohttp import web

from sketchpilot.clock import Clock, WallClock
from sketchpilot.control.autopilot import AutopilotParams
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.orbit import OrbitParams
from sketchpilot.control.station import StationParams, build_station, tracks_in_thread
from sketchpilot.drone.factory import DroneHandle, add_drone_arguments, build_drone
from sketchpilot.errors import SketchpilotError, UsageError
from sketchpilot.events import EventBus
from sketchpilot.log.live import FlightLogger
from sketchpilot.sketch import check_speed_limit
from sketchpilot.vision.factory import TRACKER_HELP, TRACKER_KINDS, check_tracker, tracker_name
from sketchpilot.web.app import compose
from sketchpilot.web.auth import Auth, new_token
from sketchpilot.web.session import HubParams

log = logging.getLogger(__name__)

TOKEN_ENV = "SKETCHPILOT_TOKEN"
Task = tuple[str, Callable[[], Coroutine[Any, Any, None]]]
Route = tuple[str, Callable[[web.Request], Awaitable[web.StreamResponse]]]


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="fly from a web browser: live video, sketch pads, target selection",
        description=(
            "Start the drone (the built-in simulator unless --drone says otherwise), the "
            "100 Hz command loop and the web interface, then print the link to open in a "
            "browser on this computer, a phone or a tablet. The link carries an access "
            "token: anyone with it can fly the drone."
        ),
    )
    add_drone_arguments(parser)
    web_group = parser.add_argument_group("web server")
    web_group.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: this computer only; use 0.0.0.0 "
        "to let phones on your network connect)",
    )
    web_group.add_argument(
        "--port", type=int, default=8080, help="TCP port (default 8080; 0 picks a free one)"
    )
    web_group.add_argument(
        "--token",
        default=None,
        help=f"access token (default: ${TOKEN_ENV} if set, else a new random one each start)",
    )
    web_group.add_argument(
        "--allow-origin",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="another web origin (scheme://host:port) allowed to open the control connection; "
        "its host name is then accepted too (for a proxy or a name in your network)",
    )
    web_group.add_argument(
        "--speed-limit",
        type=float,
        default=0.5,
        metavar="F",
        help="initial speed limit, a fraction of full speed from 0 to 1 (default 0.5)",
    )
    web_group.add_argument(
        "--data",
        type=Path,
        default=Path("data"),
        metavar="DIR",
        help="folder for collected datasets and flight logs (default ./data)",
    )
    web_group.add_argument(
        "--tracker",
        choices=TRACKER_KINDS,
        default="default",
        help=f"the tracker for a target drawn on the video. {TRACKER_HELP} (default: default)",
    )
    web_group.add_argument(
        "--orbit-max-radius",
        type=float,
        default=OrbitParams().max_radius_m,
        metavar="M",
        help="the largest orbit radius in metres, to keep orbits inside the room "
        f"(default {OrbitParams().max_radius_m:g}); a larger orbit asked for is refused",
    )
    web_group.add_argument(
        "--study",
        metavar="NAME",
        default=None,
        help="do a user study in the page (simulator only): study1, study2, study3 or a "
        "study file; the page's study panel seats participants, times their training, "
        "judges each trial and asks their ratings; results go into DATA/studies/NAME/",
    )
    web_group.add_argument(
        "--participant",
        metavar="ID",
        default=None,
        help="with --study: seat this participant at once (else the researcher does so in "
        "the page)",
    )
    web_group.add_argument(
        "--condition",
        metavar="NAME",
        default=None,
        help="with --participant: the condition to fly first (default: the next one in "
        "the counterbalanced order)",
    )
    parser.set_defaults(func=run_serve)


@dataclass(frozen=True, slots=True)
class ServeOptions:
    host: str
    port: int
    auth: Auth
    speed_limit: float
    data_dir: Path
    orbit_max_radius_m: float = OrbitParams().max_radius_m
    tracker: str = "default"


def check_data_dir(data: Path) -> None:
    """Refuse a --data folder that cannot be made or written (it is made when first used).

    Raises:
        UsageError: it, or the nearest folder above it that exists, is a file or is not
            writable.
    """
    probe = data
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        reason = f"{probe.resolve()} is a file"
    elif not os.access(probe, os.W_OK | os.X_OK):
        reason = f"{probe.resolve()} is not writable"
    else:
        return
    raise UsageError(f"--data {data}: cannot keep photos and flight logs there ({reason})")


def _options(args: argparse.Namespace, environ: dict[str, str]) -> ServeOptions:
    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be 0-65535, got {args.port}")
    token = args.token or environ.get(TOKEN_ENV) or new_token()
    try:
        # This computer's name, and its name on the local network (mDNS, as phones see it).
        names = frozenset({socket.gethostname(), f"{socket.gethostname()}.local"})
        auth = Auth(token, frozenset(args.allow_origin), args.host, names)
        speed_limit = check_speed_limit(args.speed_limit)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        OrbitParams(max_radius_m=args.orbit_max_radius)
    except ValueError as exc:
        raise UsageError(f"--orbit-max-radius: {exc}") from None
    check_tracker(args.tracker)  # now, not at the first selection
    check_data_dir(args.data)  # now, not at the first take-off (its flight log)
    for origin in args.allow_origin:
        if not origin.startswith(("http://", "https://")):
            raise UsageError(f"--allow-origin must look like http://host:port, got {origin!r}")
    return ServeOptions(
        args.host, args.port, auth, speed_limit, args.data, args.orbit_max_radius, args.tracker
    )


async def listen(runner: web.AppRunner, options: ServeOptions) -> str:
    """Serve `runner`'s application on the options' host and port (0: any free port);
    returns the link to open, its token included.

    Raises:
        SketchpilotError: the address is in use or not this computer's.
    """
    site = web.TCPSite(runner, options.host, options.port)
    try:
        await site.start()
    except OSError as exc:
        raise SketchpilotError(
            f"cannot listen on {options.host}:{options.port}: {exc.strerror or exc}"
        ) from None
    port = options.port
    if port == 0 and runner.addresses:
        port = int(runner.addresses[0][1])
    shown_host = "127.0.0.1" if options.host in ("0.0.0.0", "") else options.host
    if ":" in shown_host:
        shown_host = f"[{shown_host}]"
    return f"http://{shown_host}:{port}/?token={options.auth.token}"


async def until_cancelled(link: str, on_ready: Callable[[str], None] | None) -> None:
    """Tell `on_ready` the link (if given), then wait until cancelled (Ctrl-C)."""
    if on_ready is not None:
        on_ready(link)
    with contextlib.suppress(asyncio.CancelledError):
        await asyncio.Event().wait()


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True, slots=True)
class ServeAddOn:
    """What a front end over `serve` adds to the server (a study in the page): the
    flight logger, tasks to run beside it, GET and POST routes (behind the token), and
    its rule for the page's controls (see `Hub`)."""

    title: str
    flight_logger: FlightLogger
    tasks: tuple[Task, ...] = ()
    routes: tuple[Route, ...] = ()
    posts: tuple[Route, ...] = ()
    refusal: Callable[[str], str | None] | None = None


# Builds the add-on for `serve --study NAME`: (name, drone, clock, data folder,
# participant or None, condition or None).
# `sketchpilot.studies` registers it on the serve command (the web package does not
# import the studies, which are a front end over it).
StudyAddOn = Callable[[str, DroneHandle, Clock, Path, str | None, str | None], ServeAddOn]
STUDY_ADD_ON = "study_add_on"


def run_serve(args: argparse.Namespace) -> int:
    options = _options(args, dict(os.environ))
    clock = WallClock()
    try:
        handle = build_drone(args, clock)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.study is None:
        if args.participant is not None or args.condition is not None:
            raise UsageError("--participant and --condition go with --study NAME")
        return asyncio.run(serve(handle, options, clock, out=sys.stdout))
    add_on: StudyAddOn | None = getattr(args, STUDY_ADD_ON, None)
    if add_on is None:
        raise UsageError("--study is not available: sketchpilot's studies are not installed")
    if args.condition is not None and args.participant is None:
        raise UsageError("--condition goes with --participant ID")
    study = add_on(args.study, handle, clock, options.data_dir, args.participant, args.condition)
    print(f"Study: {study.title}", file=sys.stdout)
    return asyncio.run(
        serve(
            handle,
            options,
            clock,
            out=sys.stdout,
            flight_logger=study.flight_logger,
            tasks=study.tasks,
            routes=study.routes,
            posts=study.posts,
            refusal=study.refusal,
        )
    )


async def serve(
    handle: DroneHandle,
    options: ServeOptions,
    clock: Clock,
    *,
    out: TextIO,
    assisted: bool = True,
    on_ready: Callable[[str], None] | None = None,
    flight_logger: FlightLogger | None = None,
    tasks: Sequence[Task] = (),
    routes: Sequence[Route] = (),
    tracker_seed: int | None = None,
    posts: Sequence[Route] = (),
    refusal: Callable[[str], str | None] | None = None,
) -> int:
    """Connect the drone, serve until cancelled (Ctrl-C), then land and close.

    assisted: with tracking, orbit and dataset collection (`Flight`); False flies
    MANUAL only. on_ready: called with the link (token included) once listening.
    flight_logger: writes each flight's log (default: one into options.data_dir).
    tasks: more (name, coroutine function) pairs to run beside the server.
    routes, posts: more (path, handler) GET and POST routes (behind the token, like
    the others). refusal: a rule for the page's controls (`Hub`).
    tracker_seed: seeds the tracker's random numbers, for repeatable runs.
    """
    drone = handle.drone
    await drone.connect()
    logger = flight_logger or FlightLogger(
        options.data_dir,
        clock,
        metadata={"drone": type(drone).__name__, "tracker": tracker_name(options.tracker)},
    )
    bus = EventBus()
    # The flight log hears everything first, then the pages hear the flight's notices.
    bus.subscribe(logger.on_event)
    orbit = OrbitParams(max_radius_m=options.orbit_max_radius_m)
    in_thread = tracks_in_thread(options.tracker, clock)
    flight = FlightParams(track_in_thread=in_thread, autopilot=AutopilotParams(orbit=orbit))
    station = build_station(
        drone,
        clock,
        StationParams(assisted=assisted, flight=flight),
        bus=bus,
        collector=logger.collector(),
        tracker_seed=tracker_seed,
        tracker=options.tracker,
    )
    page = compose(
        station,
        options.auth,
        params=HubParams(speed_limit=options.speed_limit),
        background=[("flight log", lambda: logger.run(drone)), *tasks],
        data_dir=options.data_dir,
        refusal=refusal,
    )
    bus.subscribe(page.hub.hear)
    app = page.app
    for path, handler in routes:
        app.router.add_get(path, handler)
    for path, handler in posts:
        app.router.add_post(path, handler)
    runner = web.AppRunner(app, access_log=None)
    await runner.setup()
    try:
        link = await listen(runner, options)
        print("sketchpilot is running. Open this link in a browser:", file=out)
        print(f"    {link}", file=out)
        if not _is_loopback(options.host):
            print(
                "Listening on the network: anyone who has this link can fly the drone. "
                "Use the computer's address instead of 127.0.0.1 on other devices.",
                file=out,
            )
        print("Press Ctrl-C to land and stop.", file=out, flush=True)
        await until_cancelled(link, on_ready)
    finally:
        await station.land_if_flying()
        await runner.cleanup()
        await station.aclose()
        logger.close()
        await drone.close()
    return 0
