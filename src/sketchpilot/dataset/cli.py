"""`sketchpilot dataset export|stats|reconstruct|zip`: work with a collected dataset folder."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from sketchpilot.errors import CollectionError, UsageError

from .archive import write_zip
from .coco import write_coco
from .reconstruct_cli import add_reconstruct_parser
from .reconstruct_layout import RECONSTRUCTION_DIR, read_registration
from .stats import COVERAGE_BINS, collection_stats, registration_stats
from .store import Collection, read_collection
from .yolo import write_yolo


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "dataset",
        help="export a collected dataset (COCO, YOLO, zip, 3D model) or print its statistics",
        description=(
            "Work with a dataset collected while tracking: a folder with images/ and "
            "samples.jsonl, as written under the data folder during a flight."
        ),
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    export = actions.add_parser(
        "export",
        help="write COCO annotations.json or YOLO label files",
        description=(
            "coco writes DIR/annotations.json (one box per image, one category per label); "
            "yolo writes DIR/labels/*.txt, DIR/classes.txt and DIR/data.yaml."
        ),
    )
    export.add_argument("directory", metavar="DIR", type=Path, help="the collection folder")
    export.add_argument("--format", choices=("coco", "yolo"), required=True)
    export.set_defaults(func=_export)

    stats = actions.add_parser(
        "stats",
        help="print the image count, the mean PSR and the view coverage",
        description=(
            f"View coverage is the fraction of the {COVERAGE_BINS} azimuth bins of "
            f"{360 // COVERAGE_BINS} degrees around the object that hold at least one image "
            "(from ground truth in the simulator, from the drone's heading otherwise)."
        ),
    )
    stats.add_argument("directory", metavar="DIR", type=Path, help="the collection folder")
    stats.add_argument("--json", action="store_true", help="print one JSON object")
    stats.set_defaults(func=_stats)

    add_reconstruct_parser(actions)

    archive = actions.add_parser("zip", help="write the collection as one zip file")
    archive.add_argument("directory", metavar="DIR", type=Path, help="the collection folder")
    archive.add_argument("--out", type=Path, required=True, help="the zip file to write")
    archive.set_defaults(func=_zip)


def _open(directory: Path) -> Collection:
    if not directory.is_dir():
        raise UsageError(f"{directory} is not a folder")
    try:
        return read_collection(directory)
    except CollectionError as exc:
        raise UsageError(str(exc)) from None


def _export(args: argparse.Namespace) -> int:
    collection = _open(args.directory)
    if args.format == "coco":
        path = write_coco(collection)
        print(f"wrote {path} ({len(collection.samples)} images)")
    else:
        root = write_yolo(collection)
        print(f"wrote YOLO labels for {len(collection.samples)} images in {root}")
    return 0


def _stats(args: argparse.Namespace) -> int:
    collection = _open(args.directory)
    stats = collection_stats(collection.samples)
    flags = read_registration(args.directory / RECONSTRUCTION_DIR)
    registration = None if flags is None else registration_stats(collection.samples, flags)
    if args.json:
        out: dict[str, object] = {
            "images": stats.images,
            "mean_psr": stats.mean_psr,
            "coverage": stats.coverage,
            "covered_bins": stats.covered_bins,
            "coverage_source": stats.coverage_source,
            "labels": list(stats.labels),
        }
        out["registration"] = (
            None
            if registration is None
            else {
                "registered": registration.registered,
                "images": registration.images,
                "covered_bins": registration.covered_bins,
                "not_registered": list(registration.missing),
            }
        )
        print(json.dumps(out))
        return 0
    mean = "n/a" if stats.mean_psr is None else f"{stats.mean_psr:.1f}"
    print(f"images:    {stats.images}")
    print(f"mean PSR:  {mean}")
    print(
        f"coverage:  {stats.coverage:.0%} ({stats.covered_bins} of {COVERAGE_BINS} bins, "
        f"from {stats.coverage_source})"
    )
    if registration is not None:
        share = registration.registered / registration.images if registration.images else 0
        print(
            f"3D model:  {registration.registered} of {registration.images} photos registered "
            f"({share:.0%}), covering {registration.covered_bins} of {COVERAGE_BINS} bins"
        )
        if registration.missing:
            missing = ", ".join(f"#{i}" for i in registration.missing[:20])
            more = " ..." if len(registration.missing) > 20 else ""
            print(f"           not registered: {missing}{more}")
    print(f"labels:    {', '.join(stats.labels) or 'none'}")
    if collection.torn_tail:
        print("note: the last line of samples.jsonl was cut short and is ignored")
    return 0


def _zip(args: argparse.Namespace) -> int:
    _open(args.directory)
    count = write_zip(args.directory, args.out)
    print(f"wrote {args.out} ({count} images)")
    return 0
