"""`sketchpilot emulate px4` and `sketchpilot emulate ardupilot`."""

from __future__ import annotations

import argparse
import asyncio
from typing import Any

from sketchpilot.clock import WallClock
from sketchpilot.drone.mavlink.wire import Flavour

_WHO = {
    Flavour.PX4: "PX4 (offboard body velocity in OFFBOARD mode)",
    Flavour.ARDUPILOT: "ArduPilot Copter (body-frame velocity in GUIDED mode)",
}


def register_emulator(subparsers: argparse._SubParsersAction[Any]) -> None:
    for flavour in Flavour:
        parser = subparsers.add_parser(
            flavour.value,
            help=f"a simulated {_WHO[flavour].split(' (')[0]} vehicle over MAVLink",
            description=(
                f"Run the simulator behind MAVLink 2 as {_WHO[flavour]} presents itself: "
                "heartbeats, telemetry, command ACKs, arming, take-off, landing, mode changes, "
                "a few parameters and a camera whose RTP/H.264 video goes to UDP port 5600. "
                "It sends from the host to host:OUT-PORT, where PX4's offboard link sends, so "
                "an SDK listening on udpin://0.0.0.0:14540 (MAVSDK, sketchpilot serve --drone "
                "mavlink) finds it with no option. Stop with Ctrl-C."
            ),
        )
        parser.add_argument(
            "--host",
            default="127.0.0.1",
            help="address to send to and listen on (default 127.0.0.1, this computer only)",
        )
        parser.add_argument(
            "--out-port",
            type=int,
            default=14540,
            metavar="N",
            help="UDP port the ground station listens on (default 14540)",
        )
        parser.add_argument(
            "--local-port",
            type=int,
            default=14580,
            metavar="N",
            help="the vehicle's own UDP port (default 14580, as PX4 SITL; 0 picks a free one)",
        )
        parser.add_argument(
            "--video-port",
            type=int,
            default=5600,
            metavar="N",
            help="UDP port the RTP video goes to (default 5600, QGroundControl's)",
        )
        parser.add_argument(
            "--deny-arm",
            metavar="REASON",
            default=None,
            help="refuse every arming with this reason (to try a ground station's error path)",
        )
        parser.add_argument(
            "--sim-seed", type=int, default=0, metavar="N", help="seed for the simulator's noise"
        )
        parser.set_defaults(func=_run_cli, flavour=flavour)


def _run_cli(args: argparse.Namespace) -> int:
    from sketchpilot.errors import UsageError
    from sketchpilot.sim.emulate.mavlink.emulator import EmulatorConfig
    from sketchpilot.sim.emulate.mavlink.intent import VehicleConfig

    try:
        config = EmulatorConfig(
            host=args.host,
            local_port=args.local_port,
            out_port=args.out_port,
            video_port=args.video_port,
        )
        vehicle = VehicleConfig(
            flavour=args.flavour, video_port=args.video_port, arm_denied_reason=args.deny_arm
        )
    except ValueError as exc:
        raise UsageError(str(exc).replace("out port", "--out-port")) from exc
    if args.sim_seed < 0:
        raise UsageError(f"--sim-seed must not be negative, got {args.sim_seed}")
    return asyncio.run(_serve(config, vehicle, args.sim_seed))


async def _serve(config: Any, vehicle: Any, seed: int) -> int:
    from sketchpilot.drone.sim import SimDrone
    from sketchpilot.sim.config import SimConfig
    from sketchpilot.sim.emulate.mavlink.emulator import MavlinkEmulator

    clock = WallClock()
    sim = SimDrone(SimConfig(seed=seed), clock=clock, paced=True)
    emulator = MavlinkEmulator(sim, clock=clock, vehicle=vehicle, config=config)
    try:
        await sim.connect()
        await emulator.start()
        print(
            f"{vehicle.flavour.value} vehicle on UDP {config.host}:{emulator.local_port}, "
            f"sending to {config.host}:{config.out_port}; video RTP/H.264 to "
            f"{config.host}:{config.video_port}. Ctrl-C stops it.",
            flush=True,
        )
        await emulator.serve_forever()
    finally:
        await emulator.close()
        await sim.close()
    return 0
