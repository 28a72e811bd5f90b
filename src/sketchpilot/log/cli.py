"""`sketchpilot report FLIGHT.mcap --out DIR`: the figures and metrics of a flight."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from sketchpilot.errors import FlightLogError, UsageError

from .reader import read_flight_log, repair_flight_log
from .report import FLIGHT_PATH_PNG, METRICS_JSON, TIMELINE_PNG, write_report


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "report",
        help="draw a flight's path and timeline and compute its metrics from its log",
        description=(
            f"Read a flight log (an MCAP file, also one cut short by a crash) and write "
            f"{FLIGHT_PATH_PNG} (the path seen from above, with the start, the targets and "
            f"the crashes), {TIMELINE_PNG} (altitude, commands, PSR and mode over time) and "
            f"{METRICS_JSON} (duration, distance flown, crashes, targets reached, images "
            "collected, view coverage) into the output folder."
        ),
    )
    parser.add_argument("log", metavar="FLIGHT.mcap", type=Path, help="the flight log")
    parser.add_argument("--out", type=Path, required=True, help="the folder to write into")
    parser.add_argument("--json", action="store_true", help="also print the metrics as JSON")
    parser.add_argument(
        "--repair",
        metavar="FIXED.mcap",
        type=Path,
        help="also rewrite a log cut short as a complete MCAP file for other MCAP tools",
    )
    parser.set_defaults(func=_report)


def _report(args: argparse.Namespace) -> int:
    if not args.log.is_file():
        raise UsageError(f"{args.log} is not a file")
    try:
        record = read_flight_log(args.log)
        metrics = write_report(record, args.out)
    except FlightLogError as exc:
        raise UsageError(str(exc)) from None
    if args.repair is not None:
        count = repair_flight_log(args.log, args.repair)
        print(f"wrote {args.repair} ({count} messages)")
    if args.json:
        print(json.dumps(metrics.to_json()))
        return 0
    cut = "" if record.complete else " (the log was cut short)"
    print(f"flight of {metrics.duration_s:.1f} s{cut}: {metrics.distance_m:.1f} m flown")
    print(f"crashes: {metrics.crashes}, images: {metrics.images}, coverage: {metrics.coverage:.0%}")
    for target in metrics.targets:
        when = "not reached" if target.reached_s is None else f"reached at {target.reached_s:.1f} s"
        print(f"target {target.name}: {when}")
    print(f"wrote {FLIGHT_PATH_PNG}, {TIMELINE_PNG} and {METRICS_JSON} in {args.out}")
    return 0
