"""`sketchpilot emulate tello`: the command line of the Tello emulator."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import signal
from typing import Any

from sketchpilot.clock import WallClock
from sketchpilot.drone.tello.commands import CONTROL_UDP_PORT
from sketchpilot.drone.tello.mapping import TELLO_FPS, TELLO_HFOV_DEG
from sketchpilot.errors import UsageError
from sketchpilot.sim.config import CameraParams, SimConfig
from sketchpilot.sim.emulate.tello.config import TelloEmulatorConfig
from sketchpilot.sim.emulate.tello.emulator import TelloEmulator


def tello_sim_config(render_width_px: int = 480, render_height_px: int = 360) -> SimConfig:
    """A simulator configuration with a Tello-like camera: 4:3, 70 deg horizontally.

    It renders at `render_width_px` x `render_height_px` (cheaper than 960x720); the
    emulator scales the images up for the video stream.
    """
    camera = dataclasses.replace(
        CameraParams.load(),
        width_px=render_width_px,
        height_px=render_height_px,
        hfov_deg=TELLO_HFOV_DEG,
        fps=TELLO_FPS,
    )
    return SimConfig(camera=camera)


def register_emulator(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "tello",
        help="a simulated DJI/Ryze Tello on UDP (SDK 2.0 text protocol)",
        description=(
            "Run the simulator behind the Tello SDK: commands on UDP port 8889, the state "
            "string to the client's port 8890, H.264 video to its port 11111 after "
            "`streamon`. Any Tello client on this computer can fly it: point it at the "
            "address below instead of 192.168.10.1. Stop with Ctrl-C."
        ),
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1, this computer only)",
    )
    parser.add_argument(
        "--port-base",
        type=int,
        default=CONTROL_UDP_PORT,
        metavar="N",
        help="listen for commands on port N and send the state to port N+1 and the video "
        "to port N+2222 of the client (default 8889: the Tello's own 8889, 8890, 11111)",
    )
    parser.add_argument(
        "--auto-land",
        type=float,
        default=15.0,
        metavar="SECONDS",
        help="land after this long without a command (default 15, as a Tello)",
    )
    parser.add_argument(
        "--sim-seed", type=int, default=0, metavar="N", help="seed for the simulator's noise"
    )
    parser.set_defaults(func=_run_cli)


def _run_cli(args: argparse.Namespace) -> int:
    try:
        config = TelloEmulatorConfig.from_port_base(
            args.port_base, host=args.host, auto_land_s=args.auto_land
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    if args.sim_seed < 0:
        raise UsageError(f"--sim-seed must not be negative, got {args.sim_seed}")
    return asyncio.run(_serve(config, args.sim_seed))


async def _serve(config: TelloEmulatorConfig, seed: int) -> int:
    from sketchpilot.drone.sim import SimDrone

    clock = WallClock()
    sim = SimDrone(dataclasses.replace(tello_sim_config(), seed=seed), clock=clock, paced=True)
    emulator = TelloEmulator(sim, clock=clock, config=config, truth=lambda: sim.last_truth)
    await emulator.start()
    print(
        f"Tello emulator listening on {config.host}:{emulator.port}; state goes to the "
        f"client's port {config.state_port}, video to its port {config.video_port}. "
        "Ctrl-C stops it.",
        flush=True,
    )
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    # A polite kill (SIGTERM) stops it as Ctrl-C does: the simulator process is closed.
    with contextlib.suppress(NotImplementedError, RuntimeError):
        loop.add_signal_handler(signal.SIGTERM, stop.set)
    try:
        await stop.wait()
    finally:
        await emulator.close()
    return 0
