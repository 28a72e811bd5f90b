"""YOLO export: ``labels/000001.txt`` per image, ``classes.txt`` and ``data.yaml``.

Each label file has one line ``class x_center y_center width height``, all four
normalised by the image size to [0, 1]; classes are numbered from 0 in label order and
listed one per line in ``classes.txt``. The ``images/`` and ``labels/`` folders side by
side are the layout YOLO trainers expect; ``data.yaml`` names the classes for them.
"""

from __future__ import annotations

import json
from pathlib import Path

from sketchpilot.errors import CollectionError

from .sample import DatasetSample
from .store import Collection

LABELS_DIR = "labels"
CLASSES_FILE = "classes.txt"
DATA_YAML = "data.yaml"


def yolo_line(sample: DatasetSample, class_id: int) -> str:
    """The label line of one sample (6 decimals, newline included)."""
    box = sample.box_px
    w, h = sample.width_px, sample.height_px
    values = (box.cx / w, box.cy / h, box.w / w, box.h / h)
    return f"{class_id} " + " ".join(f"{v:.6f}" for v in values) + "\n"


def write_yolo(collection: Collection, out_dir: Path | None = None) -> Path:
    """Write the YOLO files into out_dir (by default the collection folder); returns it.

    Raises:
        CollectionError: a file cannot be written.
    """
    root = collection.directory if out_dir is None else Path(out_dir)
    class_ids = {label: i for i, label in enumerate(collection.labels)}
    try:
        labels = root / LABELS_DIR
        labels.mkdir(parents=True, exist_ok=True)
        for sample in collection.samples:
            name = Path(sample.image_file).with_suffix(".txt").name
            (labels / name).write_text(yolo_line(sample, class_ids[sample.label]))
        (root / CLASSES_FILE).write_text("".join(f"{label}\n" for label in class_ids))
        # JSON strings are valid YAML scalars, so labels need no YAML library to quote.
        names = "".join(f"  {i}: {json.dumps(label)}\n" for label, i in class_ids.items())
        where = json.dumps(str(root.resolve()))
        (root / DATA_YAML).write_text(f"path: {where}\ntrain: images\nval: images\nnames:\n{names}")
    except OSError as exc:
        raise CollectionError(f"cannot write the YOLO files in {root}: {exc}") from None
    return root
