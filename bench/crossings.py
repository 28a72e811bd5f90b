"""How honest the learned tracker's `ok` is when its target crosses behind something.

A textured disc passes behind a textured bar or post (`sketchpilot.vision.synthetic.
CrossingScene`), one texture per seed; the learned tracker follows it from the first
frame. For each scene and setting it prints, over the seeds: the frames reported ok,
those on the disc (IoU at least 0.5), those off it (the disc wholly hidden, or IoU
under 0.3: a photo of the bar), and the seeds with frames off it. The dataset keeps a
photo only of an ok frame, so the frames off the disc are the ones that matter.

Scenes: `bar` is bench/tracker.py's synth-behind-bar (a 24 px disc behind a 50 px
bar), `post` a 50 px disc behind a 70 px post, `small` an 8 px disc behind a 40 px bar.
Settings: the shipped one, and each `--vary NAME=VALUE` (a `LearnedParams` field; may be
given more than once) beside it, on the same frames.

    python bench/crossings.py [--scenes bar,post,small] [--seeds 1-30]
                              [--vary fade_share=0 ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.synthetic import CrossingParams, CrossingScene

sys.path.insert(0, str(Path(__file__).resolve().parent))
from tracker import OFF_TARGET_IOU
from tracker_loo import OkCount

SCENES = {
    "bar": CrossingParams(speed_px_per_frame=1.0, n_frames=160),
    "post": CrossingParams(
        speed_px_per_frame=1.0, n_frames=160, radius_px=25, start_x_px=40, bar_width_px=70
    ),
    "small": CrossingParams(
        speed_px_per_frame=1.0, n_frames=120, radius_px=4, start_x_px=90, bar_width_px=40
    ),
}
# IoU of an ok frame on the disc (off it: under OFF_TARGET_IOU, as bench/tracker.py).
ON_IOU = 0.5


def run(params: LearnedParams, crossing: CrossingParams, seed: int) -> OkCount:
    """The ok frames of one crossing: on the disc, off it, in all."""
    scene = CrossingScene(crossing, np.random.default_rng(seed))
    tracker = LearnedTracker(params, np.random.default_rng(0))
    tracker.init(scene.frame(0), scene.box(0))
    count = OkCount()
    for k in range(1, scene.n_frames):
        result = tracker.update(scene.frame(k))
        if result.ok:
            iou = result.box_px.iou(scene.box(k))
            off = scene.visible_share(k) == 0 or iou < OFF_TARGET_IOU
            count = count + OkCount(int(iou >= ON_IOU), int(off), 1)
    return count


def seed_range(text: str) -> list[int]:
    """'1-30' or '1,4,8' as seeds."""
    try:
        if "-" in text:
            first, last = (int(part) for part in text.split("-", 1))
            return list(range(first, last + 1))
        return [int(part) for part in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"seeds as 1-30 or 1,4,8, got {text!r}") from exc


def setting(text: str) -> tuple[str, float]:
    """'fade_share=0' as (name, value), the name a LearnedParams field."""
    name, _, value = text.partition("=")
    if name not in {f.name for f in dataclasses.fields(LearnedParams)} or not value:
        raise argparse.ArgumentTypeError(
            f"NAME=VALUE with NAME a LearnedParams field, got {text!r}"
        )
    try:
        number = float(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{name} needs a number, got {value!r}") from exc
    return name, int(number) if number.is_integer() and "." not in value else number


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--scenes", default="bar,post,small", help="comma-separated: bar,post,small"
    )
    parser.add_argument(
        "--seeds", type=seed_range, default=seed_range("1-30"), help="1-30 or 1,4,8"
    )
    parser.add_argument(
        "--vary", type=setting, action="append", default=[], help="NAME=VALUE beside the shipped"
    )
    args = parser.parse_args(argv)
    scenes = args.scenes.split(",")
    unknown = [s for s in scenes if s not in SCENES]
    if unknown:
        parser.error(f"unknown scene(s) {', '.join(unknown)}; choose from {', '.join(SCENES)}")
    settings = {"shipped": LearnedParams()}
    for name, value in args.vary:
        try:
            settings[f"{name}={value}"] = dataclasses.replace(LearnedParams(), **{name: value})
        except (TypeError, ValueError) as exc:
            parser.error(f"{name}={value}: {exc}")
    seeds = args.seeds
    print(
        f"seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}), the learned tracker; ok frames off the disc:"
    )
    for scene in scenes:
        print(f"\n{scene}:")
        for label, params in settings.items():
            count, off_seeds = OkCount(), []
            for seed in seeds:
                one = run(params, SCENES[scene], seed)
                count = count + one
                if one.off:
                    off_seeds.append(f"{seed}:{one.off}")
            share = count.off / max(count.ok, 1)
            print(
                f"  {label:<22} ok {count.ok:5d}  on the disc {count.on:5d}  off it {count.off:4d}"
                f" ({share:5.1%})  seeds off: {' '.join(off_seeds) or 'none'}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
