"""`sketchpilot dataset reconstruct DIR`: a 3D model of a collection, with a progress bar.

The bar goes to stderr when stderr is a terminal. `--progress json` writes one JSON
object per step to stderr instead (``{"stage": "extract", "done": 8, "total": 60}``),
which is how the web page's "Build 3D model" follows a reconstruction it runs as a
child process: ``python -m sketchpilot.dataset.reconstruct_cli DIR ...`` (the same
command without the rest of sketchpilot's command line, which is slower to import).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from sketchpilot.errors import ReconstructionError, SketchpilotError

from .reconstruct_layout import Matcher

if TYPE_CHECKING:
    from .reconstruct import Progress
    from .reconstruct_export import ReconstructionReport

_STAGE_NAMES = {
    "check": "checking",
    "extract": "features",
    "match": "matching",
    "verify": "checking pairs",
    "map": "registering",
    "align": "aligning",
    "export": "writing",
}
_BAR_WIDTH = 30


_DESCRIPTION = (
    "Run structure from motion (COLMAP) on a collection's photos and write "
    "DIR/reconstruction/: the COLMAP model (binary and text), transforms.json for "
    "NeRF and Gaussian-splatting tools (nerfstudio's layout), points.ply, "
    "preview.png and report.json. The model is scaled to metres and placed in "
    "the drone's frame from the drone's own positions (the simulator's ground "
    "truth, or dead reckoning from telemetry). Takes about a second per photo "
    "on two cores. The collection itself is not changed."
)


def add_reconstruct_parser(actions: argparse._SubParsersAction[Any]) -> None:
    parser = actions.add_parser(
        "reconstruct",
        help="build a 3D model (COLMAP, nerfstudio transforms.json) of a collection",
        description=_DESCRIPTION,
    )
    _add_arguments(parser)


def _add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", metavar="DIR", type=Path, help="the collection folder")
    parser.add_argument(
        "--matcher",
        choices=[m.value for m in Matcher],
        default=Matcher.EXHAUSTIVE.value,
        help="exhaustive matches every pair of photos (best, slower for long collections); "
        "sequential matches each photo with the next --overlap ones (default exhaustive)",
    )
    parser.add_argument(
        "--overlap",
        type=int,
        default=10,
        metavar="N",
        help="with --matcher sequential: photos matched after each one (default 10)",
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=-1,
        metavar="N",
        help="CPU threads for COLMAP (default: all cores)",
    )
    parser.add_argument("--json", action="store_true", help="print report.json's content")
    parser.add_argument(
        "--progress",
        choices=("bar", "json", "none"),
        default="bar",
        help="progress on stderr: a bar (on a terminal only), JSON lines, or nothing",
    )
    parser.set_defaults(func=_reconstruct)


def _reconstruct(args: argparse.Namespace) -> int:
    # COLMAP (pycolmap) loads only here: every other command starts without it.
    import pycolmap

    from .reconstruct import ReconstructOptions, reconstruct

    # (Not UsageError: importing sketchpilot.cli would load every command's modules.)
    if not args.directory.is_dir():
        raise ReconstructionError(f"{args.directory} is not a folder")
    try:
        options = ReconstructOptions(
            matcher=Matcher(args.matcher), overlap=args.overlap, threads=args.threads
        )
    except ValueError as exc:
        raise ReconstructionError(str(exc)) from None
    # COLMAP logs every step to stderr; only its errors, unless asked with -v.
    pycolmap.logging.minloglevel = 0 if getattr(args, "verbose", 0) else 2
    bar = ProgressPrinter(sys.stderr, args.progress)
    try:
        report = reconstruct(args.directory, options, bar)
    finally:
        bar.finish()
    if args.json:
        print(json.dumps(report.to_json()))
    else:
        print(summary(report))
    return 0


class ProgressPrinter:
    """Writes `Progress` updates to a stream as a one-line bar or as JSON lines."""

    def __init__(self, stream: IO[str], mode: str) -> None:
        self._stream = stream
        self._mode = mode if mode != "bar" or stream.isatty() else "none"
        self._shown = False

    def __call__(self, progress: Progress) -> None:
        if self._mode == "json":
            line = {"stage": progress.stage.value, "done": progress.done, "total": progress.total}
            self._stream.write(json.dumps(line) + "\n")
            self._stream.flush()
        elif self._mode == "bar":
            self._stream.write("\r" + progress_bar(progress))
            self._stream.flush()
            self._shown = True

    def finish(self) -> None:
        if self._shown:
            self._stream.write("\n")
            self._stream.flush()


def progress_bar(progress: Progress, width: int = _BAR_WIDTH) -> str:
    """One line: the stage, a bar of `width` characters and done/total."""
    filled = round(progress.fraction * width)
    name = _STAGE_NAMES[progress.stage.value]
    count = f" {progress.done}/{progress.total}" if progress.total > 1 else ""
    return f"{name:<15}[{'#' * filled}{'.' * (width - filled)}]{count:<10}"


def summary(report: ReconstructionReport) -> str:
    """What a user reads after a reconstruction."""
    missing = [i for i, r in zip(report.sample_indices, report.registered, strict=True) if not r]
    lines = [
        f"model:      {report.directory}",
        f"registered: {report.registered_count} of {report.images} photos "
        f"({report.registered_share:.0%})",
        f"points:     {report.points} (mean track length {report.mean_track_length:.1f}, "
        f"mean reprojection error {report.mean_reprojection_error_px:.2f} px)",
        f"intrinsics: {report.intrinsics}",
    ]
    if report.fit is None:
        lines.append("scale:      unknown (the photos carry no drone positions)")
    else:
        fit = report.fit
        lines.append(
            f"scale:      metres, from {fit.source}: fit residual {fit.residual_rms_m * 100:.1f} "
            f"cm RMS over {fit.inliers} of {fit.photos} photos "
            f"({fit.all_rms_m * 100:.1f} cm over all)"
        )
    if missing:
        shown = ", ".join(f"#{i}" for i in missing[:20]) + (" ..." if len(missing) > 20 else "")
        lines.append(f"not registered: {shown}")
    lines.append(f"time:       {report.total_s:.0f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """`sketchpilot dataset reconstruct` on its own (errors as the full command shows them)."""
    parser = argparse.ArgumentParser(
        prog="sketchpilot dataset reconstruct", description=_DESCRIPTION
    )
    _add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return _reconstruct(args)
    except SketchpilotError as exc:
        print(f"sketchpilot dataset: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
