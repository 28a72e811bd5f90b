"""Tracker benchmark: our trackers (paper MOSSE, the filter, the learned default) against OpenCV's.

Runs, in one process and on the same frames, `paper`, `filter`, `filter+nano` (the
filter with its learned re-detector on) and `learned` (NanoTrack v2 run by sketchpilot
with a checking filter, `sketchpilot.vision.learned`) from sketchpilot, OpenCV's legacy
MOSSE, KCF and CSRT, and NanoTrack v2 as OpenCV runs it (`cv2.TrackerNano` on the model
files sketchpilot ships), every tracker on one thread, on:

(a) synthetic sequences rendered by `sketchpilot.vision.synthetic`;
(b) sequences rendered by the simulator (`sketchpilot.sim.engine.SimWorld`) as the
    drone flies scripted paths around the ball, with the simulator's ground truth;
(c) real sequences when --seq-root is given (more than once for several folders),
    laid out as <seq>/img/*.jpg and <seq>/groundtruth_rect.txt (x,y,w,h a line; NaN
    lines mark the target absent and are left unscored, as OTB and UAV123 do).

The trackers take turns on each frame, so that they share the machine's load alike.
It prints per sequence and frame-weighted per group: success AUC (21 IoU thresholds),
precision at 20 px, fps of `update` alone and its p99 time, the share of frames
reported lost, and `ok-off`: the frames reported ok with the box off the target (IoU
under 0.3, or the target hidden) out of those reported ok; success AUC and fps by
box-size class (longer side under 16 px, 16-48, over 48); the filter and the learned
tracker against the better of CSRT and NanoTrack (the goals: AUC ratio, fps ratio against
CSRT, p99, no size class below CSRT); the filter tracker's PSR on frames with IoU
>= 0.5 against frames below; its update time by box size.
OTB conventions: the first frame is not scored; a tracker that reports lost keeps its
last box.

    python bench/tracker.py [--seq-root DIR ...] [--scale S] [--seed N] [--only NAME]
                            [--trackers learned,filter,cv-csrt,nano]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.default import DefaultParams, DefaultTracker
from sketchpilot.vision.factory import make_tracker
from sketchpilot.vision.learned import LearnedTracker
from sketchpilot.vision.redetect import create_nano
from sketchpilot.vision.score import Score, pooled, score, success_auc
from sketchpilot.vision.synthetic import (
    CrossingParams,
    CrossingScene,
    SyntheticParams,
    SyntheticScene,
)
from sketchpilot.vision.tracker import Tracker

Image = npt.NDArray[np.uint8]
ALL_TRACKERS = (
    "paper",
    "filter",
    "filter+nano",
    "learned",
    "cv-mosse",
    "cv-kcf",
    "cv-csrt",
    "nano",
)
# The goals compare our trackers with the better of these two.
RIVALS = ("cv-csrt", "nano")
SIZE_CLASSES = ("<16", "16-48", ">48")
# The box sides, px, that --timing-only times.
TIMING_SIDES = (8, 12, 16, 32, 64, 100, 150)


@dataclass
class Sequence:
    name: str
    group: str  # "synthetic", "sim" or "real"
    frames: list[Image]
    truth: list[BoxPx | None]


@dataclass
class Run:
    boxes: list[BoxPx] = field(default_factory=list)
    ok: list[bool] = field(default_factory=list)
    psr: list[float] = field(default_factory=list)
    update_s: list[float] = field(default_factory=list)
    # Frames the learned tracker's network was asked about (learned only).
    asked: int = 0


class OpenCvTracker:
    """An OpenCV tracker behind our interface; a lost frame keeps the last box."""

    def __init__(self, create: Callable[[], cv2.Tracker]) -> None:
        self._create = create
        self._tracker = create()
        self._box = BoxPx(0, 0, 1, 1)

    def init(self, image: Image, box: BoxPx) -> None:
        self._tracker = self._create()
        self._box = box
        rect = (round(box.x), round(box.y), max(1, round(box.w)), max(1, round(box.h)))
        self._tracker.init(image, rect)

    def update(self, image: Image) -> tuple[BoxPx, bool, float]:
        try:
            ok, rect = self._tracker.update(image)
        except cv2.error:
            ok, rect = False, (0, 0, 0, 0)
        if ok and rect[2] > 0 and rect[3] > 0:
            self._box = BoxPx(*(float(v) for v in rect))
        return self._box, bool(ok), math.nan


class OurTracker:
    """One of sketchpilot's trackers by name; "filter+nano" is the filter with its
    learned re-detector on (`DefaultParams.redetect`)."""

    def __init__(self, kind: str, seed: int) -> None:
        self._kind, self._seed = kind, seed
        self._tracker: Tracker = self._make()

    def _make(self) -> Tracker:
        rng = np.random.default_rng(self._seed)
        if self._kind == "filter+nano":
            return DefaultTracker(DefaultParams(redetect=True), rng)
        return make_tracker(self._kind, rng)

    def init(self, image: Image, box: BoxPx) -> None:
        self._tracker = self._make()
        self._tracker.init(image, box)

    def update(self, image: Image) -> tuple[BoxPx, bool, float]:
        result = self._tracker.update(image)
        return result.box_px, result.ok, result.psr

    @property
    def asked(self) -> int:
        """Frames the learned tracker's network was asked about since init (0 for others)."""
        tracker = self._tracker
        return tracker.asked if isinstance(tracker, LearnedTracker) else 0


def build_trackers(seed: int, names: list[str]) -> dict[str, OurTracker | OpenCvTracker]:
    makers: dict[str, Callable[[], OurTracker | OpenCvTracker]] = {
        "paper": lambda: OurTracker("paper", seed),
        "filter": lambda: OurTracker("filter", seed),
        "filter+nano": lambda: OurTracker("filter+nano", seed),
        "learned": lambda: OurTracker("learned", seed),
        "cv-mosse": lambda: OpenCvTracker(cv2.legacy.TrackerMOSSE_create),
        "cv-kcf": lambda: OpenCvTracker(cv2.TrackerKCF_create),
        "cv-csrt": lambda: OpenCvTracker(cv2.TrackerCSRT_create),
        # NanoTrack v2 on the model files sketchpilot ships.
        "nano": lambda: OpenCvTracker(create_nano),
    }
    return {name: makers[name]() for name in names}


# -- sequences -----------------------------------------------------------------


SYNTHETIC = {
    "synth-zoom-in": SyntheticParams(radius_px=20, scale_end=2.2, turn_end_rad=0.8, n_frames=150),
    "synth-shrink-fast": SyntheticParams(
        radius_px=40, scale_end=0.45, turn_end_rad=-1.0, path_px=(220, 110), n_frames=100
    ),
    "synth-small-pan": SyntheticParams(
        radius_px=8, scale_end=1.3, turn_end_rad=0.5, pan_px_per_frame=2.0, n_frames=120
    ),
    "synth-large": SyntheticParams(
        radius_px=75, scale_end=1.0, turn_end_rad=0.7, path_px=(120, 60), n_frames=100
    ),
    "synth-occluded": SyntheticParams(
        radius_px=25, scale_end=1.2, path_px=(60, 30), n_frames=120, occluded_frames=(50, 65)
    ),
}


# A target passing slowly behind a textured bar (a post), hidden for about 30 frames.
CROSSINGS = {
    "synth-behind-bar": CrossingParams(speed_px_per_frame=1.0, n_frames=160),
    "synth-behind-post": CrossingParams(
        speed_px_per_frame=1.0, n_frames=160, radius_px=25, start_x_px=40, bar_width_px=70
    ),
}


def synthetic_sequences(seed: int) -> Iterator[Sequence]:
    for i, (name, params) in enumerate(SYNTHETIC.items()):
        scene = SyntheticScene(params, np.random.default_rng([seed, i]))
        frames = [scene.frame(k) for k in range(scene.n_frames)]
        truth: list[BoxPx | None] = [scene.box(k) for k in range(scene.n_frames)]
        occluded = params.occluded_frames
        if occluded is not None:
            # Under the card there is nothing to find: leave those frames unscored.
            for k in range(occluded[0], occluded[1]):
                truth[k] = None
        yield Sequence(name, "synthetic", frames, truth)
    for i, (name, crossing) in enumerate(CROSSINGS.items()):
        scene = CrossingScene(crossing, np.random.default_rng([seed, 100 + i]))
        frames = [scene.frame(k) for k in range(scene.n_frames)]
        # Wholly behind the bar there is nothing to find: unscored, and ok there is off.
        truth = [scene.box(k) if scene.visible_share(k) > 0 else None for k in range(len(frames))]
        yield Sequence(name, "synthetic", frames, truth)


# Simulator paths around the ball: (name, frames, start/end radius m, arc rad, yaw wobble rad).
SIM_PATHS = (
    ("sim-orbit", 90, 1.4, 1.4, 1.2, 0.18),
    ("sim-approach", 90, 2.0, 0.8, 0.6, 0.12),
)


def sim_sequences() -> Iterator[Sequence]:
    """The drone flies scripted paths around the ball; ground truth from the simulator."""
    try:
        from sketchpilot.geometry import Pose
        from sketchpilot.sim.config import SimConfig
        from sketchpilot.sim.engine import SimWorld
    except ImportError as exc:  # the simulator is optional for this benchmark
        print(f"skipping simulator sequences: {exc}", file=sys.stderr)
        return
    world = SimWorld(SimConfig())
    try:
        bx, by, bz = world.truth(0).object("ball").position_m
        for name, n, r0, r1, arc, wobble in SIM_PATHS:
            frames: list[Image] = []
            truth: list[BoxPx | None] = []
            for k in range(n):
                t = k / (n - 1)
                radius = r0 + (r1 - r0) * t
                angle = math.pi - arc / 2 + arc * t
                x, y = bx + radius * math.cos(angle), by + radius * math.sin(angle)
                # Facing the ball, give or take a wobble, so that it moves in the image.
                yaw = math.atan2(by - y, bx - x) + wobble * math.sin(5.0 * math.pi * t)
                z = bz + 0.15 + 0.12 * math.sin(3.0 * math.pi * t)
                try:
                    world.place(Pose(x, y, z, yaw))
                except ValueError:
                    continue  # a pose inside the furniture or a wall: skip it
                frame = world.render()
                ball = frame.truth.object("ball")
                if not frames and (ball.box_px is None or not ball.visible):
                    continue  # start on a frame where the ball is in view
                frames.append(frame.image)
                truth.append(ball.box_px if ball.visible else None)
            if len(frames) > 1:
                yield Sequence(name, "sim", frames, truth)
    finally:
        world.close()


def _parse_truth(line: str, scale: float) -> BoxPx | None:
    values = [float(v) for v in line.replace("\t", ",").replace(" ", ",").split(",") if v]
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        return None
    if values[2] <= 0 or values[3] <= 0:
        return None
    return BoxPx(*values).scaled(scale)


def real_sequences(root: Path, scale: float) -> Iterator[Sequence]:
    for seq_dir in sorted(p for p in root.iterdir() if p.is_dir()):
        images = sorted((seq_dir / "img").glob("*.jpg"))
        truth_file = seq_dir / "groundtruth_rect.txt"
        if not images or not truth_file.is_file():
            print(f"skipping {seq_dir.name}: no img/*.jpg or groundtruth_rect.txt", file=sys.stderr)
            continue
        lines = [ln for ln in truth_file.read_text().splitlines() if ln.strip()]
        n = min(len(images), len(lines))
        frames = []
        for path in images[:n]:
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None:
                raise SystemExit(f"cannot read {path}")
            if scale != 1.0:
                size = (round(image.shape[1] * scale), round(image.shape[0] * scale))
                image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
            frames.append(image)
        truth = [_parse_truth(ln, scale) for ln in lines[:n]]
        if truth[0] is None:
            print(f"skipping {seq_dir.name}: no box on the first frame", file=sys.stderr)
            continue
        yield Sequence(seq_dir.name, "real", frames, truth)


# -- running and reporting -----------------------------------------------------


def run_sequence(seq: Sequence, seed: int, names: list[str]) -> dict[str, Run]:
    trackers = build_trackers(seed, names)
    runs = {name: Run() for name in trackers}
    first = seq.truth[0]
    assert first is not None
    for tracker in trackers.values():
        tracker.init(seq.frames[0], first)
    names = list(trackers)
    for i, image in enumerate(seq.frames[1:]):
        # Take turns, starting with a different tracker on each frame.
        for name in names[i % len(names) :] + names[: i % len(names)]:
            t0 = time.perf_counter()
            box, ok, confidence = trackers[name].update(image)
            elapsed = time.perf_counter() - t0
            run = runs[name]
            run.boxes.append(box)
            run.ok.append(ok)
            run.psr.append(confidence)
            run.update_s.append(elapsed)
    for name, tracker in trackers.items():
        if isinstance(tracker, OurTracker):
            runs[name].asked = tracker.asked
    return runs


def seq_score(seq: Sequence, run: Run) -> Score:
    pairs = [(b, t) for b, t in zip(run.boxes, seq.truth[1:], strict=True) if t is not None]
    return score([b for b, _ in pairs], [t for _, t in pairs])


@dataclass
class Timing:
    total_s: float = 0.0
    updates: int = 0
    samples: list[float] = field(default_factory=list)

    def add(self, run: Run) -> None:
        self.total_s += sum(run.update_s)
        self.updates += len(run.update_s)
        self.samples.extend(run.update_s)

    @property
    def fps(self) -> float:
        return self.updates / self.total_s if self.total_s > 0 else math.inf

    @property
    def p99_ms(self) -> float:
        return float(np.percentile(self.samples, 99)) * 1e3 if self.samples else math.nan

    @property
    def median_ms(self) -> float:
        return float(np.median(self.samples)) * 1e3 if self.samples else math.nan


def _row(name: str, s: Score, timing: Timing, lost: float, wrong: tuple[int, int]) -> str:
    return (
        f"  {name:<12} AUC {s.success_auc:5.3f}  P@20 {s.precision_20px:5.3f}  "
        f"fps {timing.fps:7.0f}  median {timing.median_ms:6.2f} ms  p99 {timing.p99_ms:6.2f} ms  "
        f"lost {lost:5.1%}  ok-off {wrong[0]:4d}/{wrong[1]:4d}"
    )


# An ok frame whose box overlaps the truth by less than this (or with the target
# absent) is one the dataset collector would keep with the background in it.
OFF_TARGET_IOU = 0.3


def wrong_ok(seq: Sequence, run: Run) -> tuple[int, int]:
    """(frames reported ok but off the target, frames reported ok)."""
    wrong = sum(
        ok and (truth is None or box.iou(truth) < OFF_TARGET_IOU)
        for box, truth, ok in zip(run.boxes, seq.truth[1:], run.ok, strict=True)
    )
    return wrong, sum(run.ok)


def psr_report(label: str, pairs: list[tuple[float, float]]) -> None:
    """The PSR on frames tracked well, badly, and with the target hidden (IoU -1)."""
    good = np.array([p for p, iou in pairs if iou >= 0.5 and math.isfinite(p)])
    bad = np.array([p for p, iou in pairs if 0 <= iou < 0.5 and math.isfinite(p)])
    hidden = np.array([p for p, iou in pairs if iou < 0 and math.isfinite(p)])
    print(f"\nPSR of the filter tracker, {label} frames (IoU against ground truth):")
    classes = (("IoU >= 0.5", good), ("IoU <  0.5", bad), ("hidden    ", hidden))
    for what, values in classes:
        if values.size == 0:
            print(f"  {what}: no frames")
            continue
        q = np.percentile(values, [5, 25, 50, 75, 95])
        print(
            f"  {what}: {values.size:5d} frames  p5 {q[0]:5.1f}  p25 {q[1]:5.1f}  "
            f"median {q[2]:5.1f}  p75 {q[3]:5.1f}  p95 {q[4]:5.1f}"
        )
    if good.size and (bad.size or hidden.size):
        print("  threshold  kept-good  kept-bad  kept-hidden  (share of each class at or above it)")
        for thr in (5, 6, 7, 8, 9, 10, 12, 15):
            shares = [f"{np.mean(v >= thr):9.1%}" if v.size else "        -" for _, v in classes]
            print(f"  {thr:9d}  " + "  ".join(shares))


def timing_by_size(seed: int, kinds: tuple[str, ...] = ("learned",)) -> None:
    """The trackers' update time on synthetic targets of several sizes, each alone,
    and, where CSRT is among them, each other's mean time against CSRT's by size.

    Wall-clock times include whatever else the machine runs; the thread's CPU time
    (`time.thread_time`) leaves out the time the process waited for a core, so on a
    loaded machine its percentiles are the nearer to what a quiet one would show.
    """
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    means: dict[tuple[str, int], float] = {}
    for kind in kinds:
        print(
            f"\n{kind} update time by box side (640x360, synthetic, 120 frames "
            f"each; load average {load:.1f} on {os.cpu_count()} cores):"
        )
        for side in TIMING_SIDES:
            params = SyntheticParams(radius_px=side / 2, scale_end=1.0, path_px=(120, 60))
            scene = SyntheticScene(params, np.random.default_rng([seed, side]))
            frames = [scene.frame(k) for k in range(scene.n_frames)]
            tracker = build_trackers(seed, [kind])[kind]
            tracker.init(frames[0], scene.box(0))
            wall, cpu = [], []
            for image in frames[1:]:
                t0, c0 = time.perf_counter(), time.thread_time()
                tracker.update(image)
                wall.append(time.perf_counter() - t0)
                cpu.append(time.thread_time() - c0)
            means[kind, side] = float(np.mean(wall))
            q = np.percentile(wall, [50, 99]) * 1e3
            c = np.percentile(cpu, [50, 99]) * 1e3
            print(
                f"  {side:4d} px: wall median {q[0]:5.2f} ms  p99 {q[1]:6.2f} ms  max "
                f"{max(wall) * 1e3:6.2f} ms   CPU median {c[0]:5.2f} ms  p99 {c[1]:5.2f} ms  "
                f"max {max(cpu) * 1e3:5.2f} ms"
            )
    if "cv-csrt" not in kinds:
        return
    print("\nmean update time by box side, CSRT's over each tracker's (10: ten times faster):")
    for kind in (k for k in kinds if k != "cv-csrt"):
        ratios = "  ".join(
            f"{side} px x{means['cv-csrt', side] / means[kind, side]:5.1f}" for side in TIMING_SIDES
        )
        print(f"  {kind:12s} {ratios}")


def size_class(box: BoxPx) -> str:
    """The box-size class of a ground-truth box, by its longer side in pixels."""
    side = max(box.w, box.h)
    return SIZE_CLASSES[0] if side < 16 else SIZE_CLASSES[1] if side <= 48 else SIZE_CLASSES[2]


@dataclass
class Tally:
    """Every scored frame of one tracker in one group: IoU, size class, update time."""

    ious: list[float] = field(default_factory=list)
    classes: list[str] = field(default_factory=list)
    update_s: list[float] = field(default_factory=list)

    def add(self, seq: Sequence, run: Run) -> None:
        for box, truth, elapsed in zip(run.boxes, seq.truth[1:], run.update_s, strict=True):
            if truth is not None:
                self.ious.append(box.iou(truth))
                self.classes.append(size_class(truth))
                self.update_s.append(elapsed)

    def by_class(self, cls: str) -> tuple[int, float, float]:
        """(frames, success AUC, fps) over the frames of one size class."""
        ious = [i for i, c in zip(self.ious, self.classes, strict=True) if c == cls]
        times = [t for t, c in zip(self.update_s, self.classes, strict=True) if c == cls]
        fps = len(times) / sum(times) if times and sum(times) > 0 else math.nan
        return len(ious), success_auc(ious), fps


def report_classes(group: str, names: list[str], tallies: dict[tuple[str, str], Tally]) -> None:
    print(f"\nsuccess AUC and fps by box size (longer side, px), {group}:")
    for cls in SIZE_CLASSES:
        cells = []
        for name in names:
            n, auc, fps = tallies[(group, name)].by_class(cls)
            if n:
                cells.append(f"{name} {auc:5.3f} @{fps:5.0f}")
        if cells:
            n = tallies[(group, names[0])].by_class(cls)[0]
            print(f"  {cls:>5} ({n:4d} frames): " + "  ".join(cells))


def report_goals(
    group: str,
    names: list[str],
    scores: dict[tuple[str, str], list[Score]],
    timings: dict[tuple[str, str], Timing],
    tallies: dict[tuple[str, str], Tally],
    ours: str = "learned",
) -> None:
    """One of ours (the learned default or the filter) against the better of CSRT and
    NanoTrack, as the goals read."""
    rivals = [r for r in RIVALS if r in names]
    if ours not in names or not rivals:
        return
    auc = {n: pooled(scores[(group, n)]).success_auc for n in names}
    best = max(rivals, key=lambda r: auc[r])
    print(f"\ngoals, {group}: {ours} against the better of {' and '.join(rivals)} ({best})")
    ratio = auc[ours] / auc[best] if auc[best] else math.inf
    print(f"  success AUC x{ratio:5.3f} vs {best} (goal >= 1.05)")
    if "cv-csrt" in names:
        fps = timings[(group, ours)].fps / timings[(group, "cv-csrt")].fps
        print(f"  fps x{fps:5.1f} vs cv-csrt, by total update time (goal >= 10)")
    print(f"  update p99 {timings[(group, ours)].p99_ms:5.2f} ms over all frames")
    for cls in SIZE_CLASSES:
        n, mine, _ = tallies[(group, ours)].by_class(cls)
        if n and "cv-csrt" in names:
            theirs = tallies[(group, "cv-csrt")].by_class(cls)[1]
            mark = "ok" if mine >= theirs else "BELOW"
            print(f"  {cls:>5}: AUC {mine:5.3f} vs cv-csrt {theirs:5.3f} ({mark})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--seq-root",
        type=Path,
        action="append",
        default=[],
        help="folder of real sequences (UAV123 layout); may be given more than once",
    )
    parser.add_argument(
        "--scale", type=float, default=0.5, help="resize real frames by S (0.5: 720p -> 360p)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed for every random choice")
    parser.add_argument(
        "--only", action="append", default=[], help="run only sequences whose name has this"
    )
    parser.add_argument(
        "--trackers",
        default=",".join(ALL_TRACKERS),
        help=f"comma-separated trackers to run (default: all of {', '.join(ALL_TRACKERS)})",
    )
    parser.add_argument("--no-synthetic", action="store_true", help="skip the synthetic set")
    parser.add_argument("--no-sim", action="store_true", help="skip the simulator's sequences")
    parser.add_argument(
        "--timing-only",
        action="store_true",
        help="only the update time by box side (wall clock and CPU) of learned and filter, "
        "or of those of --trackers (with cv-csrt among them, each one's speed against CSRT's)",
    )
    args = parser.parse_args(argv)
    if not 0.05 <= args.scale <= 4.0:
        parser.error("--scale must be in [0.05, 4]")
    for root in args.seq_root:
        if not root.is_dir():
            parser.error(f"--seq-root {root} is not a folder")
    names = [n.strip() for n in args.trackers.split(",") if n.strip()]
    unknown = sorted(set(names) - set(ALL_TRACKERS))
    if unknown or not names:
        parser.error(f"unknown trackers {unknown}; choose from {', '.join(ALL_TRACKERS)}")
    # One thread for every OpenCV tracker (NanoTrack's network included), as ours use one.
    cv2.setNumThreads(1)
    ours = tuple(n for n in ("learned", "filter") if n in names)
    if args.timing_only:
        timed = names if args.trackers != parser.get_default("trackers") else ["learned", "filter"]
        timing_by_size(args.seed, tuple(timed))
        return 0
    # NanoTrack logs a harmless warning on each start on this OpenCV build.
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)

    sources: list[Iterator[Sequence]] = []
    if not args.no_synthetic:
        sources.append(synthetic_sequences(args.seed))
    if not args.no_sim:
        sources.append(sim_sequences())
    for root in args.seq_root:
        sources.append(real_sequences(root, args.scale))

    scores: dict[tuple[str, str], list[Score]] = {}
    timings: dict[tuple[str, str], Timing] = {}
    tallies: dict[tuple[str, str], Tally] = {}
    lost: dict[tuple[str, str], list[bool]] = {}
    off_target: dict[tuple[str, str], tuple[int, int]] = {}
    asked: dict[tuple[str, str], int] = {}
    psr_pairs: dict[str, list[tuple[float, float]]] = {}
    for source in sources:
        for seq in source:
            if args.only and not any(o in seq.name for o in args.only):
                continue
            runs = run_sequence(seq, args.seed, names)
            h, w = seq.frames[0].shape[:2]
            sides = [max(t.w, t.h) for t in seq.truth if t is not None]
            print(
                f"\n{seq.name} ({seq.group}, {len(seq.frames)} frames, {w}x{h}, "
                f"box side {min(sides):.0f}-{max(sides):.0f} px)"
            )
            for name in names:
                run = runs[name]
                s = seq_score(seq, run)
                timing = Timing()
                timing.add(run)
                off = wrong_ok(seq, run)
                print(_row(name, s, timing, 1.0 - float(np.mean(run.ok)), off))
                for group in (seq.group, "all"):
                    tally = off_target.setdefault((group, name), (0, 0))
                    off_target[(group, name)] = (tally[0] + off[0], tally[1] + off[1])
                    scores.setdefault((group, name), []).append(s)
                    timings.setdefault((group, name), Timing()).add(run)
                    tallies.setdefault((group, name), Tally()).add(seq, run)
                    lost.setdefault((group, name), []).extend(run.ok)
                    asked[(group, name)] = asked.get((group, name), 0) + run.asked
            if "filter" in runs:
                filter_run = runs["filter"]
                pairs = psr_pairs.setdefault(seq.group, [])
                for box, truth, confidence in zip(
                    filter_run.boxes, seq.truth[1:], filter_run.psr, strict=True
                ):
                    # A frame without a box (the target hidden) counts as IoU -1.
                    pairs.append((confidence, -1.0 if truth is None else box.iou(truth)))

    groups = sorted({g for g, _ in scores}, key=["synthetic", "sim", "real", "all"].index)
    for group in groups:
        print(f"\nframe-weighted, {group}:")
        for name in names:
            s = pooled(scores[(group, name)])
            lost_share = 1.0 - float(np.mean(lost[(group, name)]))
            print(_row(name, s, timings[(group, name)], lost_share, off_target[(group, name)]))
        for name in names:
            if asked.get((group, name), 0) > 0:
                frames = timings[(group, name)].updates
                print(f"  {name}: network asked on {asked[(group, name)]} of {frames} frames")
        report_classes(group, names, tallies)
    for group in groups:
        for kind in ("learned", "filter"):
            report_goals(group, names, scores, timings, tallies, kind)
    for group, pairs in psr_pairs.items():
        psr_report(group, pairs)
    if not args.no_synthetic and ours:
        timing_by_size(args.seed, ours)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
