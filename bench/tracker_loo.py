"""Leave-one-sequence-out validation of the trackers' settings on real video.

For a small grid of settings (the ones that matter on drone video: the filter's cells
per pixel of a small box, the aspect search, the PSR share under which nothing learns
or with --learned the learned re-detector, the smallest window and the padding; with
--network the learned tracker's instead, `network_grid`), it runs the filter tracker
(or the learned one) on every real sequence, each at --scale (0.5: 1280x720 -> 640x360).
Then, for each sequence in turn, it picks a setting on the *other* sequences (the
cheapest whose frame-weighted success AUC there is within 0.005 of the best) and scores
it on the one left out. It prints, per sequence: the setting picked without it, its
AUC there (left out), the AUC there of the setting picked on all sequences (in sample),
and CSRT's and NanoTrack's AUC on the same frames; then the frame-weighted totals, the
ratio of the left-out total to the better of CSRT and NanoTrack, and the fps ratio to
CSRT. Every OpenCV tracker runs on one thread.

    python bench/tracker_loo.py [--seq-root DIR ...] [--scale S] [--only NAME]
                                [--learned | --network]

With --network the grid is what an ok frame needs, how many frames in a row the
checking filter may coast and whether it learns while the target fades
(`network_grid`): it also picks, on the other sequences, the
setting with the most frames ok on the target among those ok off it on at most 1 % of
their ok frames, and prints the left-out counts.

Without --seq-root it reads ../shared/data/uav123 and ../shared/data/uav-extra when they
exist, and does nothing (exit 0) when none does. Slow: 10-30 s per setting on a loaded
2-core machine (under a minute with --network), and about two minutes for CSRT; run it
under `nice`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.default import DEFAULT_ASPECT, DefaultParams, DefaultTracker
from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.redetect import create_nano
from sketchpilot.vision.score import Score, pooled, score
from sketchpilot.vision.tracker import Tracker

sys.path.insert(0, str(Path(__file__).resolve().parent))
from tracker import OFF_TARGET_IOU, OpenCvTracker, Sequence, real_sequences

DEFAULT_ROOTS = (Path("../shared/data/uav123"), Path("../shared/data/uav-extra"))
BASE = DefaultParams()


Settings = DefaultParams | LearnedParams


def network_grid() -> dict[str, Settings]:
    """The learned tracker's settings tried, cheapest first (see `pick`): the checking
    filter's PSR and the look's similarity an ok frame needs, 3 x 3, the shipped one
    first, at the shipped coasting; then the filter coasting one frame at most, and
    never (the network on every frame), at the shipped ok settings; last the fade
    check off (`fade_share` 0: the same cost, so a tie goes to the shipped one). The
    box is the network's, with NanoTrack's published settings, but on the frames the
    filter coasts, which the look's similarity also decides: the AUC picks among them,
    and the ok frames (`pick_ok`) among all."""
    out: dict[str, Settings] = {}
    base = LearnedParams()
    for psr in (base.ok_psr, 7.0, 9.0):
        for similarity in (base.ok_similarity, 0.7, 0.9):
            name = f"network ok: psr>={psr:.0f} similarity>={similarity:.1f}"
            out[name] = LearnedParams(ok_psr=psr, ok_similarity=similarity)
    for coast in range(base.coast_frames - 1, -1, -1):
        name = (
            f"network ok: psr>={base.ok_psr:.0f} similarity>={base.ok_similarity:.1f} coast={coast}"
        )
        out[name] = LearnedParams(coast_frames=coast)
    name = f"network ok: psr>={base.ok_psr:.0f} similarity>={base.ok_similarity:.1f} fade off"
    out[name] = LearnedParams(fade_share=0.0)
    return out


@dataclasses.dataclass
class OkCount:
    """Frames reported ok: on the target (IoU >= 0.5), off it (IoU < 0.3 or absent)."""

    on: int = 0
    off: int = 0
    ok: int = 0

    def __add__(self, other: OkCount) -> OkCount:
        return OkCount(self.on + other.on, self.off + other.off, self.ok + other.ok)


# An ok setting may say ok off the target on at most this share of its ok frames.
OK_OFF_SHARE = 0.01


def pick_ok(counts: dict[str, OkCount]) -> str:
    """The setting with the most ok frames on the target among those off it on at most
    OK_OFF_SHARE of their ok frames (else the one least often off)."""
    honest = {k: c for k, c in counts.items() if c.off <= OK_OFF_SHARE * max(c.ok, 1)}
    if honest:
        return max(honest, key=lambda k: honest[k].on)
    return min(counts, key=lambda k: counts[k].off / max(counts[k].ok, 1))


def grid(learned: bool) -> dict[str, Settings]:
    """The settings tried, 2 x 2 x 2 x 2 x 2, cheapest first (see `pick`).

    learned: the second axis is the learned re-detector (off, on) instead of the PSR
    share under which nothing learns (0.35, 0.5; see `DefaultParams.learn_psr_ratio`).
    The first axis is the filter's cells per pixel of a small box's side (4, or
    max_cells whatever the box; see `DefaultParams.cells_per_side`).
    """
    out: dict[str, Settings] = {}
    for cells in (4.0, 0.0):
        for second in (False, True):
            for aspect in (False, True):
                for min_window in (48.0, 64.0):
                    for padding in (2.0, 2.5):
                        params = dataclasses.replace(
                            BASE,
                            cells_per_side=cells,
                            aspect=DEFAULT_ASPECT if aspect else None,
                            min_window_px=min_window,
                            padding=padding,
                        )
                        if learned:
                            label = f"learned={'on' if second else 'off'}"
                            params = dataclasses.replace(params, redetect=second)
                        else:
                            ratio = 0.5 if second else BASE.learn_psr_ratio
                            label = f"learn<{ratio:.2f}psr"
                            params = dataclasses.replace(params, learn_psr_ratio=ratio)
                        name = (
                            f"cells/px={cells:.0f} aspect={'on' if aspect else 'off'} "
                            f"{label} minwin={min_window:.0f} pad={padding}"
                        )
                        out[name] = params
    return out


# Settings whose AUC is within this of the best count as tied; the cheapest wins.
TIE_AUC = 0.005


def pick(aucs: dict[str, float]) -> str:
    """The cheapest setting (the first in `grid` order) within TIE_AUC of the best AUC."""
    best = max(aucs.values())
    return next(k for k, v in aucs.items() if v >= best - TIE_AUC)


def run_ours(seq: Sequence, params: Settings) -> tuple[Score, float, OkCount]:
    """Score, total update seconds and ok frames of our tracker with `params` on `seq`."""
    first = seq.truth[0]
    assert first is not None
    rng = np.random.default_rng(0)
    tracker: Tracker = (
        LearnedTracker(params, rng)
        if isinstance(params, LearnedParams)
        else DefaultTracker(params, rng)
    )
    tracker.init(seq.frames[0], first)
    boxes: list[BoxPx] = []
    total = 0.0
    count = OkCount()
    for image, truth in zip(seq.frames[1:], seq.truth[1:], strict=True):
        t0 = time.perf_counter()
        result = tracker.update(image)
        total += time.perf_counter() - t0
        boxes.append(result.box_px)
        if result.ok:
            iou = -1.0 if truth is None else result.box_px.iou(truth)
            count = count + OkCount(int(iou >= 0.5), int(iou < OFF_TARGET_IOU), 1)
    return _score(seq, boxes), total, count


def run_opencv(seq: Sequence, create: Callable[[], cv2.Tracker]) -> tuple[Score, float]:
    first = seq.truth[0]
    assert first is not None
    tracker = OpenCvTracker(create)
    tracker.init(seq.frames[0], first)
    boxes: list[BoxPx] = []
    total = 0.0
    for image in seq.frames[1:]:
        t0 = time.perf_counter()
        boxes.append(tracker.update(image)[0])
        total += time.perf_counter() - t0
    return _score(seq, boxes), total


def _score(seq: Sequence, boxes: list[BoxPx]) -> Score:
    pairs = [(b, t) for b, t in zip(boxes, seq.truth[1:], strict=True) if t is not None]
    return score([b for b, _ in pairs], [t for _, t in pairs])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seq-root", type=Path, action="append", default=[])
    parser.add_argument("--scale", type=float, default=0.5)
    parser.add_argument("--only", action="append", default=[], help="only these settings")
    parser.add_argument(
        "--network",
        action="store_true",
        help="the learned tracker (NanoTrack v2 with a checking filter) instead of the "
        "filter tracker, varying what an ok frame needs",
    )
    parser.add_argument(
        "--learned",
        action="store_true",
        help="vary the learned re-detector (off, on) instead of the PSR share under which "
        "nothing learns (slower: NanoTrack runs while the filter is lost)",
    )
    args = parser.parse_args(argv)
    roots = args.seq_root or [r for r in DEFAULT_ROOTS if r.is_dir()]
    if not roots:
        print("no real sequences found (give --seq-root); nothing to validate")
        return 0
    cv2.setNumThreads(1)
    # NanoTrack logs a harmless warning on each start on this OpenCV build.
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    seqs = [s for root in roots for s in real_sequences(root, args.scale)]
    settings = network_grid() if args.network else grid(args.learned)
    if args.only:
        settings = {k: v for k, v in settings.items() if any(o in k for o in args.only)}
    names = [s.name for s in seqs]
    results: dict[str, dict[str, Score]] = {}
    times: dict[str, float] = {}
    oks: dict[str, dict[str, OkCount]] = {}
    for label, params in settings.items():
        runs = {s.name: run_ours(s, params) for s in seqs}
        results[label] = {n: r[0] for n, r in runs.items()}
        times[label] = sum(r[1] for r in runs.values())
        oks[label] = {n: r[2] for n, r in runs.items()}
        total = pooled(list(results[label].values()))
        print(f"{label:<54} AUC {total.success_auc:5.3f}  update {times[label]:6.1f} s", flush=True)
    rivals: dict[str, dict[str, Score]] = {}
    rival_times: dict[str, float] = {}
    for rival, create in (("cv-csrt", cv2.TrackerCSRT_create), ("nano", create_nano)):
        theirs = {s.name: run_opencv(s, create) for s in seqs}
        rivals[rival] = {n: r[0] for n, r in theirs.items()}
        rival_times[rival] = sum(r[1] for r in theirs.values())

    def best_on(subset: list[str]) -> str:
        return pick({k: pooled([results[k][n] for n in subset]).success_auc for k in settings})

    final = best_on(names)
    print(f"\nsetting picked on all {len(names)} sequences: {final}")
    print(
        f"\n{'left out':<14} {'frames':>6}  {'left-out AUC':>12}  {'in-sample':>9}  "
        f"{'CSRT':>5}  {'Nano':>5}  setting picked on the others"
    )
    held: list[Score] = []
    for name in names:
        picked = best_on([n for n in names if n != name])
        s = results[picked][name]
        held.append(s)
        print(
            f"{name:<14} {s.frames:6d}  {s.success_auc:12.3f}  "
            f"{results[final][name].success_auc:9.3f}  {rivals['cv-csrt'][name].success_auc:5.3f}  "
            f"{rivals['nano'][name].success_auc:5.3f}  {picked}"
        )
    out = pooled(held).success_auc
    ins = pooled(list(results[final].values())).success_auc
    csrt = pooled(list(rivals["cv-csrt"].values())).success_auc
    nano = pooled(list(rivals["nano"].values())).success_auc
    print(
        f"{'frame-weighted':<14} {sum(s.frames for s in held):6d}  {out:12.3f}  {ins:9.3f}  "
        f"{csrt:5.3f}  {nano:5.3f}"
    )
    better = max(csrt, nano)
    print(f"\nleft-out AUC / the better of CSRT and NanoTrack: x{out / better:5.3f} (goal >= 1.05)")
    fps_ratio = rival_times["cv-csrt"] / times[final] if times[final] > 0 else math.inf
    print(f"fps of the setting picked on all / CSRT's (total update time): x{fps_ratio:5.1f}")
    if args.network:
        report_ok(names, oks)
    return 0


def report_ok(names: list[str], oks: dict[str, dict[str, OkCount]]) -> None:
    """The ok settings picked on the other sequences, scored on the one left out."""

    def total(label: str, subset: list[str]) -> OkCount:
        return sum((oks[label][n] for n in subset), OkCount())

    final = pick_ok({k: total(k, names) for k in oks})
    print(f"\nok setting picked on all {len(names)} sequences: {final}")
    print(f"\n{'left out':<14} {'ok':>5} {'on':>5} {'off':>4}  (in sample: ok on off)  picked")
    held = OkCount()
    for name in names:
        others = [n for n in names if n != name]
        picked = pick_ok({k: total(k, others) for k in oks})
        c, ins = oks[picked][name], oks[final][name]
        held = held + c
        row = f"{c.ok:5d} {c.on:5d} {c.off:4d}  ({ins.ok:5d} {ins.on:5d} {ins.off:4d})"
        print(f"{name:<14} {row}  {picked}")
    ins = total(final, names)
    row = f"{held.ok:5d} {held.on:5d} {held.off:4d}  ({ins.ok:5d} {ins.on:5d} {ins.off:4d})"
    print(f"{'all':<14} {row}")


if __name__ == "__main__":
    raise SystemExit(main())
