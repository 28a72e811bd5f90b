"""`sketchpilot sim snapshot` and `sketchpilot sim demo`: the simulator from the shell."""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import sys
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any, TextIO

from sketchpilot.clock import Clock, SimClock, WallClock
from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.errors import UsageError
from sketchpilot.geometry import Pose, wrap_angle_rad
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.truth import GroundTruth

_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "sim",
        help="the built-in simulator: render a snapshot, or watch a short demo flight",
        description="The built-in simulated quadcopter and its room.",
    )
    sub = parser.add_subparsers(dest="sim_command", metavar="SIMCOMMAND", required=True)

    snap = sub.add_parser(
        "snapshot",
        help="render one front-camera frame from a pose and list the objects in view",
        description=(
            "Render one frame of the simulated front camera from a pose (default: hovering "
            "1 m over the start pad, facing the soccer ball), save it, and print the visible "
            "objects with their boxes as JSON. Room coordinates: x east, y north, z up, in "
            f"metres, origin at the centre of the floor ({_room_extent()}); yaw is "
            "counter-clockwise from east. Below z 0.2 the drone sits on whatever is under it."
        ),
    )
    snap.add_argument("--out", required=True, metavar="FILE.png", help="image file to write")
    snap.add_argument("--x", type=float, default=None, metavar="M", help="east position (m)")
    snap.add_argument("--y", type=float, default=None, metavar="M", help="north position (m)")
    snap.add_argument(
        "--z",
        type=float,
        default=None,
        metavar="M",
        help="height of the drone's centre above the floor (m)",
    )
    snap.add_argument(
        "--yaw-deg", type=float, default=None, metavar="D", help="heading (degrees, 0 = east)"
    )
    snap.set_defaults(func=_snapshot)

    demo = sub.add_parser(
        "demo",
        help="fly a short scripted flight and print its telemetry",
        description=(
            "Take off, turn towards the soccer ball, fly to it, hover and land, printing the "
            "telemetry twice a second. Runs in real time unless --fast is given."
        ),
    )
    demo.add_argument(
        "--fast", action="store_true", help="run on simulated time, as fast as the computer can"
    )
    demo.set_defaults(func=_demo)


def _room_extent() -> str:
    from sketchpilot.sim.world import World

    room = World()
    (lx, ly, lz), (px, py) = room.size_m, room.pad_m
    return (
        f"the room spans x {-lx / 2:g} to {lx / 2:g}, y {-ly / 2:g} to {ly / 2:g}, z 0 to "
        f"{lz:g}; the start pad is at x {px:g}, y {py:g}"
    )


def _usage(message: str) -> Exception:
    return UsageError(message)


def default_snapshot_pose(config: SimConfig | None = None) -> Pose:
    """Hovering at take-off height over the world's start pad, facing the ball."""
    config = config if config is not None else SimConfig()
    world = config.world
    ball = world.object("ball").center_m
    pad = world.pad_pose
    z = pad.z_m + config.airframe.half_size_m[2] + config.airframe.takeoff_height_m
    return Pose(pad.x_m, pad.y_m, z, math.atan2(ball[1] - pad.y_m, ball[0] - pad.x_m))


def _finite(name: str, value: float | None) -> None:
    if value is not None and not math.isfinite(value):
        raise _usage(f"{name} must be a finite number, got {value}")


def _snapshot(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.suffix.lower() not in _IMAGE_SUFFIXES:
        raise _usage(f"--out must end in .png or .jpg, got {str(out)!r}")
    if not out.parent.is_dir():
        raise _usage(f"--out: the folder {str(out.parent)!r} does not exist")
    for name in ("x", "y", "z", "yaw_deg"):
        _finite(f"--{name.replace('_', '-')}", getattr(args, name))
    config = SimConfig()
    base = default_snapshot_pose(config)
    pose = Pose(
        base.x_m if args.x is None else args.x,
        base.y_m if args.y is None else args.y,
        base.z_m if args.z is None else args.z,
        base.yaw_rad if args.yaw_deg is None else math.radians(args.yaw_deg),
    )
    try:
        config.world.check_pose(pose)
    except ValueError as exc:
        raise _usage(str(exc)) from None

    import cv2

    from sketchpilot.sim.engine import SimWorld

    world = SimWorld(config)
    try:
        world.place(pose)
        frame = world.render()
    except ValueError as exc:
        raise _usage(str(exc)) from None
    finally:
        world.close()
    if not cv2.imwrite(str(out), frame.image):
        raise _usage(f"could not write {str(out)!r}")
    print(json.dumps(snapshot_json(frame.truth), indent=2))
    return 0


def snapshot_json(truth: GroundTruth) -> dict[str, Any]:
    """The pose and the visible objects of one frame, as plain JSON values."""
    p = truth.pose
    objects = []
    for obj in truth.objects:
        if not obj.visible or obj.box_px is None:
            continue
        objects.append(
            {
                "name": obj.name,
                "label": obj.label,
                "box_px": [round(v, 1) for v in obj.box_px.as_list()],
                "distance_m": round(obj.distance_m, 3),
            }
        )
    return {
        "pose": {
            "x_m": round(p.x_m, 3),
            "y_m": round(p.y_m, 3),
            "z_m": round(p.z_m, 3),
            "yaw_deg": round(math.degrees(p.yaw_rad), 2),
        },
        "box_format": "x, y, w, h in pixels from the top-left corner",
        "objects": objects,
    }


# ---------------------------------------------------------------------------- demo


def _demo(args: argparse.Namespace) -> int:
    return asyncio.run(run_demo(fast=bool(args.fast), out=sys.stdout))


async def run_demo(*, fast: bool, out: TextIO, config: SimConfig | None = None) -> int:
    """The scripted demo flight; returns 0 when it landed safely, 1 otherwise."""
    from sketchpilot.drone.sim import SimDrone

    clock: Clock
    ticker: asyncio.Task[None] | None = None
    if fast:
        sim_clock = SimClock()
        drone = SimDrone(config, clock=sim_clock, paced=False)
        sim_clock.set_advance(drone.advance_to)
        clock = sim_clock
    else:
        clock = WallClock()
        drone = SimDrone(config, clock=clock, paced=True)
    await drone.connect()
    if fast:
        ticker = asyncio.create_task(sim_clock.run())
    try:
        return await _fly_demo(drone, clock, out)
    finally:
        if ticker is not None:
            ticker.cancel()
        await drone.close()


async def _fly_demo(drone: Any, clock: Clock, out: TextIO) -> int:
    start = clock.now_s()
    last_print = [-math.inf]

    def report(phase: str, *, now_anyway: bool = False) -> None:
        tel: Telemetry | None = drone.last_telemetry
        now = clock.now_s()
        if tel is None or (now - last_print[0] < 0.5 and not now_anyway):
            return
        last_print[0] = now
        out.write(
            f"t={now - start:6.2f} s  {phase:<10} state={tel.state.value:<10} "
            f"alt={tel.altitude_m:5.2f} m  yaw={math.degrees(tel.yaw_rad):7.1f} deg  "
            f"vx={tel.vx_m_s:5.2f} m/s  battery={tel.battery_pct:5.1f}%\n"
        )
        out.flush()

    async def fly(
        phase: str, until: Callable[[], bool], command: Callable[[], Command], timeout_s: float
    ) -> bool:
        deadline = clock.now_s() + timeout_s
        report(phase, now_anyway=True)
        while clock.now_s() < deadline:
            if until():
                return True
            drone.send(command())
            report(phase)
            await clock.sleep(0.01)
        return False

    def state() -> DroneState:
        tel: Telemetry | None = drone.last_telemetry
        return DroneState.LANDED if tel is None else tel.state

    def ball_bearing_error() -> float:
        truth: GroundTruth | None = drone.last_truth
        if truth is None:
            return 0.0
        return wrap_angle_rad(truth.object("ball").bearing_rad - truth.pose.yaw_rad)

    def ball_distance_m() -> float:
        truth: GroundTruth | None = drone.last_truth
        return math.inf if truth is None else truth.object("ball").distance_m

    hover = Command.hover
    steps: list[
        tuple[
            str,
            Callable[[], Awaitable[None]] | None,
            Callable[[], bool],
            Callable[[], Command],
            float,
        ]
    ] = [
        ("take off", drone.takeoff, lambda: state() is DroneState.HOVERING, hover, 10.0),
        (
            "turn",
            None,
            lambda: abs(ball_bearing_error()) < math.radians(2),
            lambda: Command.clamped(yaw_rate=2.0 * ball_bearing_error()),
            10.0,
        ),
        (
            "approach",
            None,
            lambda: ball_distance_m() < 1.5,
            lambda: Command.clamped(pitch=0.4, yaw_rate=2.0 * ball_bearing_error()),
            20.0,
        ),
        ("hover", None, lambda: False, hover, 2.0),
        ("land", drone.land, lambda: state() is DroneState.LANDED, hover, 15.0),
    ]
    for phase, request, until, command, timeout_s in steps:
        if request is not None:
            await request()
        done = await fly(phase, until, command, timeout_s)
        if state() in (DroneState.CRASHED, DroneState.EMERGENCY):
            out.write(f"the drone {state().value} during {phase!r}\n")
            return 1
        if not done and phase not in ("hover",):
            out.write(f"{phase!r} did not finish within {timeout_s:g} s\n")
            return 1
    out.write("landed safely\n")
    return 0
