"""`sketchpilot study run` and `sketchpilot study compare`: the paper's studies in the
simulator, flown by scripted pilots through the web interface."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

from sketchpilot.clock import Clock
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import SketchpilotError, UsageError
from sketchpilot.sim.config import CameraParams, SimConfig
from sketchpilot.web.cli import STUDY_ADD_ON, ServeAddOn

from .pilots import PILOTS
from .runner import StudyResult, run_study_sync
from .session import hook_up_study
from .study import BUILTIN_STUDIES, Study, StudyError, load_study


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "study",
        help="rehearse the paper's user studies in the simulator with scripted pilots",
        description=(
            "Run a user study (a study file, or one of the paper's: "
            f"{', '.join(BUILTIN_STUDIES)}) in the simulator, faster than real time. A "
            "scripted pilot flies it through the web interface as a person in a browser "
            "would; the run's flight log and report go into the data folder."
        ),
    )
    sub = parser.add_subparsers(dest="study_command", metavar="SUBCOMMAND")
    run = sub.add_parser(
        "run",
        help="one run of a study by one pilot",
        description="Fly one run of a study and print its metrics (targets reached, time, "
        "crashes, images collected, view coverage) and the path of its flight log.",
    )
    _common(run)
    run.add_argument(
        "--pilot",
        choices=PILOTS,
        required=True,
        help="sketch: sketch strokes, target selection and the assisted modes; joystick: "
        "continuous stick commands without any assistance",
    )
    run.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the run (default 0)")
    run.set_defaults(func=_run)
    compare = sub.add_parser(
        "compare",
        help="both pilots, several runs each: a table like the paper's",
        description="Run the study with each pilot N times (--runs; seeds 0 to N-1) and print "
        "targets reached (%), mean time, crashes, images collected and view coverage.",
    )
    _common(compare)
    compare.add_argument(
        "--runs", type=int, default=3, metavar="N", help="runs per pilot (default 3)"
    )
    compare.set_defaults(func=_compare)
    parser.set_defaults(func=_no_subcommand)
    # `serve --study NAME`: a person does the study in the page.
    subparsers.choices["serve"].set_defaults(**{STUDY_ADD_ON: study_in_the_page})


def study_in_the_page(name: str, handle: DroneHandle, clock: Clock, data_dir: Path) -> ServeAddOn:
    """What `serve --study NAME` adds to the server: the study's session, its flight
    log, its task and its `/api/study` route.

    Raises:
        UsageError: not the simulator, no such study, or a study that cannot be flown here.
    """
    if not isinstance(handle.drone, SimDrone):
        raise UsageError("--study needs the simulator (--drone sim): it judges from ground truth")
    try:
        study = hook_up_study(name, handle.drone, clock, data_dir)
    except (ValueError, SketchpilotError) as exc:
        raise UsageError(str(exc)) from None
    return ServeAddOn(
        study.session.study.title, study.flight_logger, tasks=study.tasks, routes=study.routes
    )


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "study", metavar="NAME", help=f"{' or '.join(BUILTIN_STUDIES)}, or a study file"
    )
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="fly with a 320 x 180 camera at 15 fps instead of the drone's 640 x 360 at "
        "30 fps: several times faster, for rehearsals and many runs",
    )
    parser.add_argument(
        "--data",
        type=Path,
        default=Path("data"),
        metavar="DIR",
        help="folder for the runs' flight logs, reports and datasets (default ./data)",
    )


def _no_subcommand(args: argparse.Namespace) -> int:
    raise UsageError("say what to do: study run NAME --pilot PILOT, or study compare NAME")


def _study(args: argparse.Namespace) -> Study:
    try:
        return load_study(args.study)
    except StudyError as exc:
        raise UsageError(str(exc)) from None


def quick_config() -> SimConfig:
    """The simulator with the smaller, slower camera of --quick."""
    camera = dataclasses.replace(CameraParams.load(), width_px=320, height_px=180, fps=15.0)
    return SimConfig(camera=camera)


def _one(study: Study, pilot: str, seed: int, args: argparse.Namespace) -> StudyResult:
    config = quick_config() if args.quick else None
    try:
        return run_study_sync(study, pilot, seed=seed, data_dir=args.data, sim_config=config)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise UsageError(f"--seed must be 0 or more, got {args.seed}")
    study = _study(args)
    result = _one(study, args.pilot, args.seed, args)
    if args.json:
        print(json.dumps(result.to_json()))
        return 0
    print(f"{study.title} ({study.name}), {result.pilot} pilot, seed {result.seed}: {result.end}")
    for target in result.targets:
        when = "not reached" if target.reached_s is None else f"reached at {target.reached_s:.1f} s"
        print(f"  target {target.name}: {when}")
    print(f"  time: {result.duration_s:.1f} s, crashes: {result.crashes}, "
          f"distance flown: {result.distance_m:.1f} m")  # fmt: skip
    print(f"  images: {result.images}, view coverage: {result.coverage:.0%}")
    print(f"  flight log: {result.log}")
    if result.report is not None:
        print(f"  report: {result.report}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    if not 1 <= args.runs <= 100:
        raise UsageError(f"--runs must be 1-100, got {args.runs}")
    study = _study(args)
    results = {p: [_one(study, p, seed, args) for seed in range(args.runs)] for p in PILOTS}
    rows = {p: summarise(study, rs) for p, rs in results.items()}
    if args.json:
        runs = {p: [r.to_json() for r in rs] for p, rs in results.items()}
        print(
            json.dumps({"study": study.name, "runs": args.runs, "summary": rows, "results": runs})
        )
        return 0
    print(f"{study.title} ({study.name}): {args.runs} run(s) per pilot")
    print(format_table(rows))
    return 0


def summarise(study: Study, results: list[StudyResult]) -> dict[str, Any]:
    """The paper's table row for one pilot's runs. Mean time counts an unfinished run
    (time limit or crash) as the time limit, as the paper did."""
    n = len(results)
    total = sum(r.targets_total for r in results)
    return {
        "runs": n,
        "targets_reached_pct": 100.0 * sum(r.targets_reached for r in results) / total
        if total
        else None,
        "mean_time_s": sum(r.duration_s for r in results) / n,
        "completed": sum(r.completed for r in results) if study.targets else None,
        "crashes": sum(r.crashes for r in results),
        "mean_images": sum(r.images for r in results) / n,
        "mean_coverage_pct": 100.0 * sum(r.coverage for r in results) / n,
    }


def format_table(rows: dict[str, dict[str, Any]]) -> str:
    header = ("pilot", "targets reached", "mean time", "completed", "crashes", "images", "coverage")
    lines = [header]
    for pilot, row in rows.items():
        pct = row["targets_reached_pct"]
        lines.append(
            (
                pilot,
                "-" if pct is None else f"{pct:.0f}%",
                f"{row['mean_time_s']:.1f} s",
                "-" if row["completed"] is None else f"{row['completed']}/{row['runs']}",
                str(row["crashes"]),
                f"{row['mean_images']:.1f}",
                f"{row['mean_coverage_pct']:.0f}%",
            )
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
                     for line in lines)  # fmt: skip
