"""`sketchpilot track`: run a tracker over a folder of images and print what it reports."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.errors import CommandRejected, UsageError
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.factory import TRACKER_HELP, TRACKER_KINDS, check_tracker, make_tracker
from sketchpilot.vision.tracker import Tracker, TrackResult

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
MAX_SCALE = 4.0


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "track",
        help="track an object through a folder of images (JSON lines out)",
        description=(
            "Track the object in the box through the images of a folder, in name order (JPEG "
            "or PNG), and print one JSON object a line for every image, the first included: "
            '{"frame": 1, "box": [x, y, w, h], "psr": 31.2, "ok": true, "held": false, '
            '"ms": 0.41}. Boxes are in pixels of the original images; psr is the tracker\'s '
            "confidence (about 20-60 on good tracking, under 7 when lost); ok says whether "
            "the tracker believes it is on the object; held, that it still follows it but "
            "is not sure enough to photograph it (the learned tracker only); ms is the "
            "time the tracker itself took."
        ),
    )
    parser.add_argument(
        "--frames", required=True, metavar="DIR", help="folder of images (.jpg, .jpeg, .png)"
    )
    parser.add_argument(
        "--box",
        required=True,
        metavar="X,Y,W,H",
        help="the object on the first image: top-left corner, width and height in pixels",
    )
    parser.add_argument(
        "--tracker",
        choices=TRACKER_KINDS,
        default="default",
        help=f"{TRACKER_HELP} (default: default)",
    )
    parser.add_argument(
        "--scale",
        type=float,
        default=1.0,
        metavar="S",
        help="resize images by S before tracking, e.g. 0.5 turns 1280x720 into 640x360 "
        "(default: 1)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed for the tracker's random numbers (default: 0)"
    )
    parser.set_defaults(func=run)


def parse_box(text: str) -> BoxPx:
    """`X,Y,W,H` as a BoxPx.

    Raises:
        UsageError: not four numbers, not finite, or a zero or negative size.
    """
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise UsageError(f"--box must be four numbers X,Y,W,H, got {text!r}") from None
    if len(values) != 4:
        raise UsageError(f"--box must be four numbers X,Y,W,H, got {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"--box values must be finite, got {text!r}")
    if values[2] <= 0 or values[3] <= 0:
        raise UsageError(f"--box width and height must be above zero, got {text!r}")
    return BoxPx(*values)


def list_images(folder: Path) -> list[Path]:
    """The folder's JPEG and PNG files in name order.

    Raises:
        UsageError: the folder is missing or holds no such images.
    """
    if not folder.is_dir():
        raise UsageError(f"--frames {folder}: no such folder")
    images = sorted(
        p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
    )
    if not images:
        raise UsageError(f"--frames {folder}: no .jpg, .jpeg or .png images in it")
    return images


def _read(path: Path, scale: float, size: tuple[int, int] | None) -> npt.NDArray[np.uint8]:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise UsageError(f"cannot read {path.name} as an image")
    if size is not None and (image.shape[1], image.shape[0]) != size:
        raise UsageError(
            f"{path.name} is {image.shape[1]}x{image.shape[0]}, the first image {size[0]}x{size[1]}"
        )
    if scale != 1.0:
        out = (max(1, round(image.shape[1] * scale)), max(1, round(image.shape[0] * scale)))
        interpolation = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
        image = cv2.resize(image, out, interpolation=interpolation)
    return np.asarray(image, np.uint8)


def _line(frame: int, result: TrackResult, scale: float, elapsed_s: float) -> str:
    box = result.box_px.scaled(1.0 / scale)
    psr = round(result.psr, 2) if math.isfinite(result.psr) else None
    record = {
        "frame": frame,
        "box": [round(v, 2) for v in box.as_list()],
        "psr": psr,
        "ok": bool(result.ok),
        "held": bool(result.held),
        "ms": round(elapsed_s * 1e3, 3),
    }
    return json.dumps(record)


def run(args: argparse.Namespace) -> int:
    scale = float(args.scale)
    if not math.isfinite(scale) or not 0.0 < scale <= MAX_SCALE:
        raise UsageError(f"--scale must be above 0 and at most {MAX_SCALE:g}, got {args.scale}")
    box = parse_box(args.box)
    check_tracker(args.tracker)
    if args.seed < 0:
        raise UsageError(f"--seed must not be negative, got {args.seed}")
    images = list_images(Path(args.frames))
    tracker = make_tracker(args.tracker, np.random.default_rng(args.seed))

    first = cv2.imread(str(images[0]), cv2.IMREAD_COLOR)
    if first is None:
        raise UsageError(f"cannot read {images[0].name} as an image")
    size = (int(first.shape[1]), int(first.shape[0]))
    if box.clipped(*size) is None:
        raise UsageError(
            f"--box {args.box} is outside the first image ({size[0]}x{size[1]} pixels)"
        )
    try:
        _track(tracker, images, box, scale, size, args.box)
    except BrokenPipeError:
        # The reader went away (as `| head` does): stop quietly, as other tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def _track(
    tracker: Tracker,
    images: list[Path],
    box: BoxPx,
    scale: float,
    size: tuple[int, int],
    box_text: str,
) -> None:
    for index, path in enumerate(images):
        image = _read(path, scale, size)
        t0 = time.perf_counter()
        if index == 0:
            try:
                result = tracker.init(image, box.scaled(scale))
            except CommandRejected as exc:
                raise UsageError(f"--box {box_text}: {exc}") from None
        else:
            result = tracker.update(image)
        elapsed = time.perf_counter() - t0
        print(_line(index + 1, result, scale, elapsed), flush=True)
