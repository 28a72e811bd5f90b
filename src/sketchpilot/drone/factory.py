"""Build the drone that `--drone` names, from parsed command-line arguments.

`add_drone_arguments(parser)` adds `--drone` (and each drone's own options);
`build_drone(args, clock)` returns a `DroneHandle`: the `Drone`, not yet connected (the
simulator's ground truth, where there is one, comes on its frames: `Frame.truth`).
Each driver adds its branch here: its options in `add_drone_arguments`, its
construction in `_BUILDERS`.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

from sketchpilot.clock import Clock
from sketchpilot.drone.api import Drone
from sketchpilot.sim.scenes import Scene

DRONE_KINDS = ("sim", "ardrone", "tello", "mavlink")


@dataclass(frozen=True, slots=True)
class DroneHandle:
    """The drone `--drone` names, not yet connected."""

    drone: Drone


def add_drone_arguments(parser: argparse.ArgumentParser) -> None:
    """Add `--drone` and the drones' own options to `parser`."""
    group = parser.add_argument_group("drone")
    group.add_argument(
        "--drone",
        choices=DRONE_KINDS,
        default="sim",
        help="which drone to fly: the built-in simulator (default), a Parrot AR.Drone 2.0 "
        "or a DJI/Ryze Tello on this computer's Wi-Fi, or a PX4 or ArduPilot vehicle over MAVLink",
    )
    group.add_argument(
        "--ardrone-host",
        default="192.168.1.1",
        metavar="HOST",
        help="AR.Drone only: its address (default 192.168.1.1, the drone's own Wi-Fi; "
        "127.0.0.1 for `sketchpilot emulate ardrone`)",
    )
    group.add_argument(
        "--ardrone-port-base",
        type=int,
        default=5550,
        metavar="N",
        help="AR.Drone only: navdata on N+4, video on N+5, AT commands on N+6 (default "
        "5550, the drone's 5554, 5555 and 5556; match `emulate ardrone --port-base`)",
    )
    group.add_argument(
        "--tello-host",
        default="192.168.10.1",
        metavar="HOST",
        help="Tello only: its address (default 192.168.10.1, the Tello's own Wi-Fi; "
        "127.0.0.1 for `sketchpilot emulate tello`)",
    )
    group.add_argument(
        "--tello-port-base",
        type=int,
        default=8889,
        metavar="N",
        help="Tello only: its command port N; state arrives on N+1 and video on N+2222 "
        "(default 8889, the Tello's 8889, 8890 and 11111)",
    )
    group.add_argument(
        "--mavlink",
        default="udpin://0.0.0.0:14540",
        metavar="URL",
        help="MAVLink only: udpin://HOST:PORT to listen where the vehicle sends (default "
        "udpin://0.0.0.0:14540, PX4's offboard link), or udpout://HOST:PORT to send to it",
    )
    group.add_argument(
        "--sim-seed",
        type=int,
        default=0,
        metavar="N",
        help="simulator only: seed for its sensor noise (default 0)",
    )
    group.add_argument(
        "--sim-quick",
        action="store_true",
        help="simulator only: a 320 x 180 camera at 15 fps instead of 640 x 360 at 30 fps "
        "(several times less CPU, for many drones on one computer)",
    )
    group.add_argument(
        "--sim-scene",
        choices=[scene.value for scene in Scene],
        default="lab",
        help="simulator only: the room; lab (default) or obstacle, the same lab with a vase "
        "beside the ball that hides it for a moment as an orbit passes behind it",
    )


def _build_sim(args: argparse.Namespace, clock: Clock) -> DroneHandle:
    # Imported here: the simulator pulls in MuJoCo, which real-drone users do not need.
    import dataclasses

    from sketchpilot.drone.sim import SimDrone
    from sketchpilot.sim.config import CameraParams, SimConfig
    from sketchpilot.sim.scenes import scene_world

    seed = int(getattr(args, "sim_seed", 0))
    if seed < 0:
        raise ValueError(f"--sim-seed must not be negative, got {seed}")
    camera = CameraParams.load()
    if getattr(args, "sim_quick", False):
        camera = dataclasses.replace(camera, width_px=320, height_px=180, fps=15.0)
    world = scene_world(Scene(getattr(args, "sim_scene", "lab")))
    config = SimConfig(camera=camera, world=world, seed=seed)
    return DroneHandle(SimDrone(config, clock=clock, paced=True))


def _build_tello(args: argparse.Namespace, clock: Clock) -> DroneHandle:
    from sketchpilot.drone.tello import TelloDrone
    from sketchpilot.drone.tello.transport import TelloAddress

    base = int(getattr(args, "tello_port_base", 8889))
    if not 1 <= base <= 65535 - 2222:
        raise ValueError(f"--tello-port-base must be in 1..{65535 - 2222}, got {base}")
    address = TelloAddress(getattr(args, "tello_host", "192.168.10.1"), base, base + 1, base + 2222)
    return DroneHandle(TelloDrone(address, clock=clock))


def _build_ardrone(args: argparse.Namespace, clock: Clock) -> DroneHandle:
    from sketchpilot.drone.ardrone import ArdroneDrone, ArdronePorts

    ports = ArdronePorts(int(getattr(args, "ardrone_port_base", 5550)))
    return DroneHandle(
        ArdroneDrone(getattr(args, "ardrone_host", "192.168.1.1"), clock=clock, ports=ports)
    )


def _build_mavlink(args: argparse.Namespace, clock: Clock) -> DroneHandle:
    from sketchpilot.drone.mavlink import MavlinkConfig, MavlinkDrone

    return DroneHandle(MavlinkDrone(MavlinkConfig(url=args.mavlink), clock=clock))


_BUILDERS: dict[str, Callable[[argparse.Namespace, Clock], DroneHandle]] = {
    "sim": _build_sim,
    "ardrone": _build_ardrone,
    "tello": _build_tello,
    "mavlink": _build_mavlink,
}


def build_drone(args: argparse.Namespace, clock: Clock) -> DroneHandle:
    """The drone named by `args.drone`, built but not connected.

    Raises:
        ValueError: an unknown drone kind or a bad drone option.
    """
    kind = getattr(args, "drone", "sim")
    builder = _BUILDERS.get(kind)
    if builder is None:
        raise ValueError(f"unknown drone {kind!r}; choose one of {', '.join(DRONE_KINDS)}")
    return builder(args, clock)
