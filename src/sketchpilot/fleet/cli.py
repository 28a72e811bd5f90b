"""`sketchpilot node` (a drone on the bus) and `sketchpilot serve --fleet` (ground station)."""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

from aiohttp import web

from sketchpilot import __version__
from sketchpilot.clock import Clock, WallClock
from sketchpilot.drone.factory import add_drone_arguments, build_drone
from sketchpilot.errors import UsageError
from sketchpilot.fleet.bus import DEFAULT_PORT, BusConfig, BusMode, check_endpoint, open_session
from sketchpilot.fleet.core import LocalFlight
from sketchpilot.fleet.gallery import GalleryServer
from sketchpilot.fleet.ground import GroundStation
from sketchpilot.fleet.info import NodeInfo
from sketchpilot.fleet.keys import check_name
from sketchpilot.fleet.node import FleetNode, NodeParams
from sketchpilot.fleet.safety import DEFAULT_LAND_AFTER_S, GroundWatchParams
from sketchpilot.fleet.site import build_fleet_app
from sketchpilot.sketch import check_speed_limit
from sketchpilot.web.cli import ServeOptions, check_data_dir, listen, until_cancelled
from sketchpilot.web.cli import _options as serve_options

LOCAL_GROUND = f"tcp/127.0.0.1:{DEFAULT_PORT}"


def _bus_arguments(parser: argparse.ArgumentParser, listen_help: str, connect_help: str) -> None:
    group = parser.add_argument_group("bus (Eclipse Zenoh)")
    group.add_argument(
        "--zenoh-listen", action="append", default=[], metavar="ENDPOINT", help=listen_help
    )
    group.add_argument(
        "--zenoh-connect", action="append", default=[], metavar="ENDPOINT", help=connect_help
    )
    group.add_argument(
        "--zenoh-multicast",
        action="store_true",
        help="find and announce others by UDP multicast on the local network (off by default)",
    )


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "node",
        help="put one drone on the fleet's bus, for a ground station (serve --fleet)",
        description=(
            "Fly one drone from the computer that reaches it (its driver, tracker, "
            "autopilot, dataset collection and flight log all run here) and put it on the "
            "bus: its camera, odometry, IMU, battery, target and state as ROS 2 topics "
            "under /NAME, and cmd_vel, takeoff, land, emergency and reset obeyed. The "
            "ground station's page flies it. Safety stays here: without a ground station "
            "the drone hovers at once, then lands after --land-after seconds."
        ),
    )
    parser.add_argument("--name", required=True, help="the drone's name: its ROS 2 namespace")
    add_drone_arguments(parser)
    _bus_arguments(
        parser,
        "also listen here, e.g. for a ROS 2 machine's zenoh-bridge-ros2dds (repeatable)",
        f"the ground station's endpoint (repeatable; default {LOCAL_GROUND}, a ground "
        "station on this computer)",
    )
    parser.add_argument(
        "--land-after",
        type=float,
        default=DEFAULT_LAND_AFTER_S,
        metavar="S",
        help=f"seconds of hovering without a ground station before landing (default "
        f"{DEFAULT_LAND_AFTER_S:g})",
    )
    parser.add_argument(
        "--video-max-fps",
        type=float,
        default=30.0,
        metavar="F",
        help="camera frames sent on the bus per second at most (default 30)",
    )
    parser.add_argument(
        "--speed-limit",
        type=float,
        default=0.5,
        metavar="F",
        help="the page's initial speed limit (0-1)",
    )
    parser.add_argument(
        "--data",
        type=Path,
        default=Path("data"),
        metavar="DIR",
        help="folder for this drone's datasets and flight logs (default ./data)",
    )
    parser.set_defaults(func=run_node)

    serve = subparsers.choices["serve"]
    group = serve.add_argument_group("fleet")
    group.add_argument(
        "--fleet",
        action="store_true",
        help="be the ground station of a fleet: every `sketchpilot node` that connects is "
        "listed and flown from the page (no drone of its own; --drone is ignored)",
    )
    _bus_arguments(
        serve,
        f"with --fleet: where nodes connect (repeatable; default tcp/0.0.0.0:{DEFAULT_PORT}, "
        "every interface)",
        "with --fleet: other Zenoh routers to join (repeatable)",
    )
    single: Callable[[argparse.Namespace], int] = serve.get_default("func")
    serve.set_defaults(func=lambda args: run_fleet(args) if args.fleet else single(args))


def _bus(
    args: argparse.Namespace,
    mode: BusMode,
    default_listen: tuple[str, ...],
    default_connect: tuple[str, ...],
) -> BusConfig:
    listen = tuple(args.zenoh_listen) or default_listen
    connect = tuple(args.zenoh_connect) or (default_connect if not args.zenoh_listen else ())
    try:
        for endpoint in (*listen, *connect):
            check_endpoint(endpoint)
        return BusConfig(mode, listen, connect, multicast=args.zenoh_multicast)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def run_node(args: argparse.Namespace) -> int:
    try:
        name = check_name(args.name)
        check_speed_limit(args.speed_limit)
        params = NodeParams(
            video_max_fps=args.video_max_fps, ground=GroundWatchParams(land_after_s=args.land_after)
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    check_data_dir(args.data)
    bus = _bus(args, BusMode.PEER, (), (LOCAL_GROUND,))
    clock = WallClock()
    try:
        handle = build_drone(args, clock)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    flight = LocalFlight(handle, clock, args.data, speed_limit=args.speed_limit, kind=args.drone)
    camera = handle.drone.camera
    info = NodeInfo(
        name,
        args.drone,
        camera.width_px,
        camera.height_px,
        camera.fps,
        camera.hfov_deg,
        __version__,
    )
    return asyncio.run(node(flight, bus, info, clock, params, args.data, out=sys.stdout))


async def node(
    flight: LocalFlight,
    bus: BusConfig,
    info: NodeInfo,
    clock: Clock,
    params: NodeParams,
    data_dir: Path,
    *,
    out: TextIO,
) -> int:
    """Connect the drone, put it on the bus, serve until cancelled, then land and close."""
    await flight.open()
    try:
        session = await asyncio.to_thread(open_session, bus)
        try:
            fleet_node = FleetNode(flight, session, info, clock, params)
            where = ", ".join(bus.connect) or "nobody (listening only)"
            print(
                f"Drone {info.name} ({info.kind}) is on the bus; ground station: {where}.", file=out
            )
            if bus.listen:
                print(f"Listening for Zenoh on {', '.join(bus.listen)}.", file=out)
            print("Press Ctrl-C to land and stop.", file=out, flush=True)
            async with asyncio.TaskGroup() as group:
                group.create_task(flight.run())
                group.create_task(fleet_node.run())
                group.create_task(GalleryServer(data_dir, session, info.name).run())
        finally:
            session.close()
    finally:
        await flight.close()
    return 0


def run_fleet(args: argparse.Namespace) -> int:
    options = serve_options(args, dict(os.environ))
    bus = _bus(args, BusMode.ROUTER, (f"tcp/0.0.0.0:{DEFAULT_PORT}",), ())
    return asyncio.run(ground(options, bus, WallClock(), out=sys.stdout))


async def ground(
    options: ServeOptions,
    bus: BusConfig,
    clock: Clock,
    *,
    out: TextIO,
    on_ready: Callable[[str], None] | None = None,
) -> int:
    """Run the ground station's router and web server until cancelled."""
    session = await asyncio.to_thread(open_session, bus)
    try:
        station = GroundStation(session, clock)
        runner = web.AppRunner(build_fleet_app(station, options.auth, clock), access_log=None)
        await runner.setup()
        try:
            link = await listen(runner, options)
            print("sketchpilot ground station is running. Open this link in a browser:", file=out)
            print(f"    {link}", file=out)
            print(f"Drone nodes connect to Zenoh at {', '.join(bus.listen)}.", file=out)
            print(
                "Press Ctrl-C to stop (the drones hover, then land by themselves).",
                file=out,
                flush=True,
            )
            await until_cancelled(link, on_ready)
        finally:
            await runner.cleanup()
    finally:
        session.close()
    return 0
