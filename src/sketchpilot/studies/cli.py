"""`sketchpilot study run`, `study compare` and `study analyze`: the paper's studies in
the simulator, flown by simulated participants through the web interface, and the
analysis of a study's results (people's or simulated) as the paper did it."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sketchpilot.clock import Clock
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import SketchpilotError, UsageError
from sketchpilot.sim.config import CameraParams, SimConfig
from sketchpilot.web.cli import STUDY_ADD_ON, ServeAddOn

from .hookup import hook_up_study
from .pilots import PILOTS, pilot_for
from .results import ResultRow, ResultsFile
from .study import BUILTIN_STUDIES, Study, StudyError, load_study

if TYPE_CHECKING:
    from .runner import StudyResult

# The statistics (SciPy), figures (Matplotlib) and the runner load when a command needs
# them, so that `sketchpilot --help` and the other commands start quickly.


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
    run.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="N",
        help="the simulated participant (their reaction time and judgement of distance are "
        "drawn from it) and the simulator's noise (default 0)",
    )
    run.add_argument(
        "--condition",
        metavar="NAME",
        help="the study's condition to fly (default: the first one the pilot's interface "
        "flies, the one with the selection first)",
    )
    run.add_argument(
        "--ideal",
        action="store_true",
        help="a pilot with no reaction delay and a perfect judgement of distance (to test "
        "the system itself, not to stand in for a participant)",
    )
    run.set_defaults(func=_run)
    compare = sub.add_parser(
        "compare",
        help="every condition, N simulated participants each: the paper's table and test",
        description="Fly the study in each of its conditions with N simulated participants "
        "(--runs; participant i is seed i in every condition, so the runs pair up), print "
        "targets reached (%), mean time, crashes, images and view coverage per condition, "
        "the paired one-tailed t-tests, and the paper's own figures beside them. The rows "
        "are written to DATA/studies/NAME/simulated.csv (`study analyze NAME --simulated`).",
    )
    _common(compare)
    compare.add_argument(
        "--runs", type=int, default=3, metavar="N", help="participants per condition (default 3)"
    )
    compare.set_defaults(func=_compare)
    analyse = sub.add_parser(
        "analyze",
        help="analyse a study's results as the paper did (means, sd, paired t-tests, figures)",
        description="Read DATA/studies/NAME/results.csv (the participants' runs in the page) "
        "or, with --simulated, simulated.csv (`study compare`), and print per condition the "
        "targets reached, time (crashes and overtime count as the limit), crashes, images, "
        "coverage and ratings with mean and standard deviation, and a paired one-tailed "
        "t-test per measure. --out DIR also draws the paper's figures there.",
    )
    analyse.add_argument(
        "study", metavar="NAME", help=f"{' or '.join(BUILTIN_STUDIES)}, or a study file"
    )
    analyse.add_argument("--json", action="store_true", help="print the analysis as JSON")
    analyse.add_argument(
        "--simulated", action="store_true", help="the simulated participants' results"
    )
    analyse.add_argument(
        "--out", type=Path, metavar="DIR", help="draw the figures (PNG) into this folder"
    )
    analyse.add_argument(
        "--data",
        type=Path,
        default=Path("data"),
        metavar="DIR",
        help="the data folder the results are in (default ./data)",
    )
    analyse.set_defaults(func=_analyze)
    parser.set_defaults(func=_no_subcommand)
    # `serve --study NAME`: a person does the study in the page.
    subparsers.choices["serve"].set_defaults(**{STUDY_ADD_ON: study_in_the_page})


def study_in_the_page(
    name: str,
    handle: DroneHandle,
    clock: Clock,
    data_dir: Path,
    participant: str | None = None,
    condition: str | None = None,
) -> ServeAddOn:
    """What `serve --study NAME` adds to the server: the study's desk (with
    `participant` seated, in `condition` when given), its flight log, its task and
    routes, and the condition's rule for the page's controls.

    Raises:
        UsageError: not the simulator, no such study, a study that cannot be flown here,
            or a participant who cannot be seated.
    """
    if not isinstance(handle.drone, SimDrone):
        raise UsageError("--study needs the simulator (--drone sim): it judges from ground truth")
    try:
        study = hook_up_study(name, handle.drone, clock, data_dir)
        if participant is not None:
            study.desk.begin(participant, condition)
    except (ValueError, SketchpilotError) as exc:
        raise UsageError(str(exc)) from None
    return ServeAddOn(
        study.desk.study.title,
        study.flight_logger,
        tasks=study.tasks,
        routes=study.routes,
        posts=study.posts,
        refusal=study.refusal,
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


def _one(
    study: Study, pilot: str, seed: int, args: argparse.Namespace, condition: str | None = None
) -> StudyResult:
    from .runner import run_study_sync

    config = quick_config() if args.quick else None
    try:
        return run_study_sync(
            study,
            pilot,
            seed=seed,
            data_dir=args.data,
            sim_config=config,
            condition=condition,
            ideal=getattr(args, "ideal", False),
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _run(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise UsageError(f"--seed must be 0 or more, got {args.seed}")
    study = _study(args)
    result = _one(study, args.pilot, args.seed, args, args.condition)
    if args.json:
        print(json.dumps(result.to_json()))
        return 0
    print(
        f"{study.title} ({study.name}), {result.pilot} pilot, condition {result.condition}, "
        f"participant {result.seed}: {result.end}"
    )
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


def simulated_row(study: Study, result: StudyResult, position: int, data_dir: Path) -> ResultRow:
    """A simulated participant's run as a results row (participant sim-NN = seed NN)."""
    log = ""
    if result.log is not None:
        try:
            log = str(result.log.resolve().relative_to(data_dir.resolve()))
        except ValueError:
            log = str(result.log)
    return ResultRow(
        study=study.name,
        participant=f"sim-{result.seed:02d}",
        condition=result.condition,
        position=position,
        pilot=result.pilot,
        seed=result.seed,
        targets_total=result.targets_total,
        targets_reached=result.targets_reached,
        completed=result.completed,
        time_s=result.duration_s,
        crashes=result.crashes,
        images=result.images,
        coverage=result.coverage,
        log=log,
    )


def _compare(args: argparse.Namespace) -> int:
    from .analysis import analyze, format_analysis
    from .paper import paper_table

    if not 1 <= args.runs <= 100:
        raise UsageError(f"--runs must be 1-100, got {args.runs}")
    study = _study(args)
    results: dict[str, list[StudyResult]] = {}
    for condition in study.conditions:
        pilot = pilot_for(condition)
        results[condition.name] = [
            _one(study, pilot, seed, args, condition.name) for seed in range(args.runs)
        ]
    rows = {c: summarise(study, rs) for c, rs in results.items()}
    table = [
        simulated_row(study, r, position, args.data)
        for position, rs in enumerate(results.values(), start=1)
        for r in rs
    ]
    ResultsFile.of(args.data, study.name, simulated=True).replace_all(table)
    analysis = analyze(study, table) if len(study.conditions) > 1 else None
    paper = paper_table(study.name)
    if args.json:
        runs = {c: [r.to_json() for r in rs] for c, rs in results.items()}
        print(
            json.dumps(
                {
                    "study": study.name,
                    "runs": args.runs,
                    "summary": rows,
                    "analysis": None if analysis is None else analysis.to_json(),
                    "paper": paper,
                    "results": runs,
                }
            )
        )
        return 0
    print(f"{study.title} ({study.name}): {args.runs} simulated participant(s) per condition")
    print(format_table(rows))
    if analysis is not None:
        print()
        print(format_analysis(analysis))
    if paper:
        print()
        print("The paper's figures:", "; ".join(f"{k}: {v}" for k, v in paper.items()))
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from .analysis import analyze, format_analysis
    from .figures import write_figures

    study = _study(args)
    results = ResultsFile.of(args.data, study.name, simulated=args.simulated)
    rows = results.read()
    if not rows:
        hint = "study compare" if args.simulated else "serve --study"
        raise UsageError(f"no results in {results.path}: run `sketchpilot {hint} {study.name}`")
    try:
        analysis = analyze(study, rows)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    figures = [] if args.out is None else write_figures(analysis, rows, args.data, args.out)
    if args.json:
        out = analysis.to_json()
        out["figures"] = [str(p) for p in figures]
        out["skipped_rows"] = results.skipped
        print(json.dumps(out))
        return 0
    print(format_analysis(analysis))
    if results.skipped:
        print(f"({results.skipped} unreadable row(s) in {results.path} skipped)")
    for path in figures:
        print(f"  figure: {path}")
    return 0


def summarise(study: Study, results: list[StudyResult]) -> dict[str, Any]:
    """The paper's table row for one condition's runs. Mean time counts an unfinished run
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
    header = (
        "condition",
        "targets reached",
        "mean time",
        "completed",
        "crashes",
        "images",
        "coverage",
    )
    lines = [header]
    for condition, row in rows.items():
        pct = row["targets_reached_pct"]
        lines.append(
            (
                condition,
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
