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
as well, for example the 60-photo orbit of the issue:

    sketchpilot collect --drone sim --target ball --orbit --seconds 60 --out /tmp/ball60
    python bench/reconstruct.py --collection /tmp/ball60

    python bench/reconstruct.py [--counts 30 60 120] [--threads N] [--matcher M]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from sketchpilot.dataset.reconstruct import Matcher, ReconstructOptions, reconstruct
from sketchpilot.dataset.reconstruct_align import camera_positions_m, drone_positions
from sketchpilot.dataset.reconstruct_export import ReconstructionReport
from sketchpilot.dataset.reconstruct_orbit import OrbitShot, render_orbit
from sketchpilot.dataset.store import read_collection
from sketchpilot.sim.config import SimConfig


def _truth_rms_m(directory: Path, report: ReconstructionReport) -> float:
    """RMS distance of the registered cameras (transforms.json's positions, after the
    alignment) to the ground-truth camera centres: truth pose plus the turned mount."""
    samples = read_collection(directory).samples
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
    return float(np.sqrt(np.mean(np.square(err)))) if err else float("nan")


def _row(label: str, directory: Path, report: ReconstructionReport) -> str:
    n = report.images
    t = report.timings_s
    rms = _truth_rms_m(directory, report)
    fit = report.fit
    residual = "n/a" if fit is None else f"{fit.residual_rms_m * 100:.1f}"
    return (
        f"{label:<28} {n:>4} {t['extract_s'] / n:>8.2f} {t['match_s'] / n:>8.2f} "
        f"{t['map_s'] / n:>8.2f} {report.total_s:>8.0f} {report.registered_share:>6.0%} "
        f"{report.points:>7} {residual:>8} {rms * 100:>8.1f}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--counts", type=int, nargs="+", default=[30, 60, 120])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--matcher", choices=[m.value for m in Matcher], default="exhaustive")
    parser.add_argument("--collection", type=Path, action="append", default=[])
    parser.add_argument("--no-baseline", action="store_true")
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
        report = reconstruct(directory, options)
        print(_row(f"{directory.name} (flown)", directory, report), flush=True)
        if not args.no_baseline:
            report = reconstruct(directory, baseline)
            print(_row("  baseline: no pair check", directory, report), flush=True)
            report = reconstruct(directory, options)  # leave the better model in place
    return 0


if __name__ == "__main__":
    sys.exit(main())
