"""`sketchpilot collect`: a headless collection flight on the simulator, for scripts.

It flies as fast as the computer allows (simulated time): takes off, turns until the
named object is in view, selects it from the simulator's ground truth (as a user's box
would), approaches it, orbits it while collecting images, lands, writes the COCO
annotations and prints the collection's statistics.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
from pathlib import Path
from typing import Any

from sketchpilot.control.autopilot import AutopilotParams, OrbitDirection
from sketchpilot.control.collect import CollectPlan, CollectReport, collect
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.headless import TRUTH_TRACKER, SimFlight
from sketchpilot.dataset.collector import CollectorParams, check_label
from sketchpilot.dataset.store import check_collection_name
from sketchpilot.errors import UsageError
from sketchpilot.vision.factory import TRACKER_HELP, TRACKER_KINDS, check_tracker


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "collect",
        help="fly the simulator round an object and collect a dataset of it, headless",
        description=(
            "Take off in the simulator, select the named object, approach it, circle it "
            "while collecting images (one a second by default), land, and write the "
            "collection with its COCO annotations. Runs faster than real time. Prints "
            "the image count, the view coverage, the mean tracker confidence (PSR) and "
            "the number of crashes."
        ),
    )
    parser.add_argument(
        "--drone",
        choices=("sim",),
        default="sim",
        help="the drone to fly: only the built-in simulator (default) can be scripted",
    )
    parser.add_argument(
        "--target",
        required=True,
        metavar="NAME",
        help="the simulator object to photograph, for example ball or plant",
    )
    parser.add_argument(
        "--out",
        required=True,
        type=Path,
        metavar="DIR",
        help="the collection folder to write (its name: letters, digits, '.', '_', '-')",
    )
    parser.add_argument(
        "--seconds",
        type=float,
        default=60.0,
        metavar="S",
        help="how long to collect, in simulated seconds (default 60)",
    )
    parser.add_argument(
        "--orbit",
        action="store_true",
        help="circle the object while collecting (without it: hover and track)",
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=10.0,
        metavar="DEG_S",
        help="orbit speed round the object, 1-45 degrees a second (default 10)",
    )
    parser.add_argument(
        "--direction",
        choices=[d.value for d in OrbitDirection],
        default=OrbitDirection.RIGHT.value,
        help="which way the drone slides while it circles (default right)",
    )
    parser.add_argument(
        "--distance",
        type=float,
        default=1.0,
        metavar="M",
        help="fly to this distance from the object before collecting, 0.5-5 m (default 1)",
    )
    parser.add_argument(
        "--label", help="the label for the images (default: the object's own label)"
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=1.0,
        metavar="HZ",
        help="images kept per second, 0.2-10 (default 1, the paper's)",
    )
    parser.add_argument(
        "--tracker",
        choices=(*TRACKER_KINDS, TRUTH_TRACKER),
        default="default",
        help=f"the tracker. {TRACKER_HELP}; truth: the simulator's ground-truth box, to "
        "judge the flight apart from tracking errors (default: default)",
    )
    parser.add_argument(
        "--angle",
        type=float,
        metavar="DEG",
        help="with --orbit: stop after going this far round the object (default: circle "
        "until the time is up)",
    )
    parser.add_argument(
        "--paper-gains",
        action="store_true",
        help="fly with the paper's PD gains (Kp = Kd = 0.25, no feed-forward) instead of "
        "the gains tuned for the AR.Drone's response",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed for the tracker (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run_collect)


def _plan(args: argparse.Namespace, label: str) -> CollectPlan:
    out: Path = args.out
    try:
        check_collection_name(out.name)
    except ValueError as exc:
        raise UsageError(f"--out: {exc}") from None
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder: choose a new folder")
    if out.exists() and any(out.iterdir()):
        raise UsageError(f"--out {out} is not empty: choose a new folder")
    for flag, value in (("--seconds", args.seconds), ("--speed", args.speed)):
        if not math.isfinite(value):
            raise UsageError(f"{flag} must be a number, got {value}")
    try:
        return CollectPlan(
            target=args.target,
            name=out.name,
            label=label,
            seconds=args.seconds,
            orbit=args.orbit,
            speed_deg_s=args.speed,
            direction=OrbitDirection(args.direction),
            radius_m=args.distance,
            angle_deg=args.angle,
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def run_collect(args: argparse.Namespace) -> int:
    from sketchpilot.sim.config import SimConfig

    config = SimConfig()
    names = config.world.names
    if args.target not in names:
        raise UsageError(
            f"no object {args.target!r} in the simulator; choose one of: {', '.join(names)}"
        )
    label = args.label if args.label is not None else config.world.object(args.target).label
    try:
        check_label(label)
    except ValueError as exc:
        raise UsageError(f"--label: {exc}") from None
    if args.seed < 0:
        raise UsageError(f"--seed must not be negative, got {args.seed}")
    plan = _plan(args, label)
    if args.tracker != TRUTH_TRACKER:
        check_tracker(args.tracker)
    try:
        collector = CollectorParams(rate_hz=args.rate)
    except ValueError as exc:
        raise UsageError(f"--rate: {exc}") from None
    args.out.parent.mkdir(parents=True, exist_ok=True)

    async def fly() -> CollectReport:
        async with SimFlight(
            config,
            tracker=args.tracker,
            seed=args.seed,
            flight_params=FlightParams(autopilot=AutopilotParams.paper())
            if args.paper_gains
            else None,
            data_dir=args.out.parent,
            collector_params=collector,
        ) as sim:
            return await collect(sim, plan)

    report = asyncio.run(fly())
    if args.json:
        print(
            json.dumps(
                {
                    "images": report.images,
                    "coverage": report.coverage,
                    "mean_psr": report.mean_psr,
                    "crashes": report.crashes,
                    "covered_bins": report.covered_bins,
                    "lost": report.lost,
                    "seconds": report.flown_s,
                    "directory": str(report.directory),
                }
            )
        )
    else:
        mean = "n/a" if report.mean_psr is None else f"{report.mean_psr:.1f}"
        print(f"collection: {report.directory}")
        print(f"images:     {report.images} in {report.flown_s:.0f} s")
        print(f"coverage:   {report.coverage:.0%} ({report.covered_bins} of 36 bins)")
        print(f"mean PSR:   {mean}")
        print(f"crashes:    {report.crashes}")
        if report.lost:
            print(f"target lost {report.lost} time(s)")
    return 0
