"""Reconstruction: time per photo for each step, registered share and accuracy.

For 30, 60 and 120 photos of the simulator's orbit of the ball (one photo a second at
10 degrees a second, as `sketchpilot collect --orbit` takes them: 300, 600 and 1200
degrees round), rendered in-process at known poses on a 1.1 m circle, it reconstructs
each collection and prints the time per photo of feature extraction, matching and
mapping, the registered share, and the RMS distance of the aligned camera positions to
the simulator's ground-truth camera positions. A baseline in the same process: the
60-photo orbit without the check of photo pairs against the drone's poses (COLMAP's own
verification only), as COLMAP runs by default.

`--collection DIR` (repeatable) reconstructs collections flown with `sketchpilot collect`
as well, for example the 60-photo orbit of the ball, and with `--telemetry-only` copies
of them stripped of their ground truth (positions dead-reckoned from telemetry):

    sketchpilot collect --drone sim --target ball --orbit --seconds 60 --out /tmp/ball60
    python bench/reconstruct.py --counts --collection /tmp/ball60
    python bench/reconstruct.py --counts --collection /tmp/ball60 --telemetry-only

    python bench/reconstruct.py [--counts 30 60 120] [--threads N] [--matcher M]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from sketchpilot.dataset.reconstruct import Matcher, ReconstructOptions, reconstruct
from sketchpilot.dataset.reconstruct_align import camera_positions_m, drone_positions, umeyama
from sketchpilot.dataset.reconstruct_export import ReconstructionReport
from sketchpilot.dataset.reconstruct_orbit import OrbitShot, render_orbit
from sketchpilot.dataset.store import SAMPLES_FILE, read_collection
from sketchpilot.sim.config import SimConfig


def _truth_rms_m(
    directory: Path, report: ReconstructionReport, truth_from: Path | None = None
) -> float:
    """RMS distance of the registered cameras (transforms.json's positions, after the
    alignment) to the ground-truth camera centres: truth pose plus the turned mount.

    truth_from: the collection holding the truth, when `directory` is a copy without it
    (dead reckoning starts at (0, 0): the model is then compared after one more
    similarity fit onto the truth, which measures its shape and scale, not its place).
    """
    samples = read_collection(truth_from or directory).samples
    drone = drone_positions(samples)
    if drone is None or drone.source != "ground truth":
        return float("nan")
    mount = SimConfig().camera_info.mount_m
    truth = camera_positions_m(drone, mount)
    index = {s.index: i for i, s in enumerate(samples)}
    frames = json.loads((directory / "reconstruction" / "transforms.json").read_text())["frames"]
    err = [
        np.linalg.norm(np.array(f["transform_matrix"])[:3, 3] - truth[index[f["sample_index"]]])
        for f in frames
    ]
    if truth_from is not None and len(frames) >= 3:
        found = np.array([np.array(f["transform_matrix"])[:3, 3] for f in frames])
        wanted = np.array([truth[index[f["sample_index"]]] for f in frames])
        placed = umeyama(found, wanted)
        err = list(np.linalg.norm(placed.apply(found) - wanted, axis=1))
        print(f"  (telemetry's scale was off by {abs(placed.scale - 1):.1%})")
    return float(np.sqrt(np.mean(np.square(err)))) if err else float("nan")


def _without_truth(directory: Path, root: Path) -> Path:
    """A copy of the collection whose samples lost their ground truth (telemetry only)."""
    copy = root / f"{directory.name}-telemetry"
    shutil.copytree(directory, copy, ignore=shutil.ignore_patterns("reconstruction", ".*"))
    lines = []
    for line in (copy / SAMPLES_FILE).read_text().splitlines():
        value = json.loads(line)
        value["truth_pose"] = None
        value["target_bearing_rad"] = None
        lines.append(json.dumps(value) + "\n")
    (copy / SAMPLES_FILE).write_text("".join(lines))
    return copy


def _row(
    label: str, directory: Path, report: ReconstructionReport, truth_from: Path | None = None
) -> str:
    n = report.images
    t = report.timings_s
    rms = _truth_rms_m(directory, report, truth_from)
    fit = report.fit
    residual = "n/a" if fit is None else f"{fit.residual_rms_m * 100:.1f}"
    return (
        f"{label:<28} {n:>4} {t['extract_s'] / n:>8.2f} {t['match_s'] / n:>8.2f} "
        f"{t['map_s'] / n:>8.2f} {report.total_s:>8.0f} {report.registered_share:>6.0%} "
        f"{report.points:>7} {residual:>8} {rms * 100:>8.1f}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--counts", type=int, nargs="*", default=[30, 60, 120])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--matcher", choices=[m.value for m in Matcher], default="exhaustive")
    parser.add_argument("--collection", type=Path, action="append", default=[])
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument(
        "--telemetry-only",
        action="store_true",
        help="reconstruct copies of the --collection folders without their ground truth "
        "(positions dead-reckoned from telemetry), judged against that truth",
    )
    args = parser.parse_args()
    options = ReconstructOptions(matcher=Matcher(args.matcher), threads=args.threads)
    baseline = ReconstructOptions(
        matcher=Matcher(args.matcher), threads=args.threads, pair_check_px=None
    )
    print(
        f"{'collection':<28} {'imgs':>4} {'extr s/i':>8} {'match s/i':>8} {'map s/i':>8} "
        f"{'total s':>8} {'reg':>6} {'points':>7} {'fit cm':>8} {'truth cm':>8}"
    )
    with tempfile.TemporaryDirectory(prefix="sketchpilot-bench-") as tmp:
        root = Path(tmp)
        for count in args.counts:
            shot = OrbitShot(count=count, span_deg=10.0 * count, speed_deg_s=10.0)
            directory = render_orbit(root, f"orbit-{count}", shot)
            report = reconstruct(directory, options)
            print(_row(f"orbit {count} (rendered)", directory, report), flush=True)
            if count == 60 and not args.no_baseline:
                report = reconstruct(directory, baseline)
                print(_row("  baseline: no pair check", directory, report), flush=True)
    for directory in args.collection:
        if args.telemetry_only:
            with tempfile.TemporaryDirectory(prefix="sketchpilot-bench-") as tmp:
                copy = _without_truth(directory, Path(tmp))
                report = reconstruct(copy, options)
                print(_row("  telemetry only", copy, report, directory), flush=True)
            continue
        report = reconstruct(directory, options)
        print(_row(f"{directory.name} (flown)", directory, report), flush=True)
        if not args.no_baseline:
            report = reconstruct(directory, baseline)
            print(_row("  baseline: no pair check", directory, report), flush=True)
            report = reconstruct(directory, options)  # leave the better model in place
    return 0


if __name__ == "__main__":
    sys.exit(main())
