from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from dataset_fakes import fill_collection, make_frame

from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.dataset.store import (
    CollectionWriter,
    check_collection_name,
    encode_jpeg,
    read_collection,
)
from sketchpilot.errors import CollectionError
from sketchpilot.geometry import BoxPx

SRC = str(Path(__file__).resolve().parents[3] / "src")


def assert_consistent(directory: Path, unlisted_allowed: int) -> list[DatasetSample]:
    """Every line names a complete JPEG of its recorded size; few images unlisted."""
    lines = (directory / "samples.jsonl").read_bytes()
    assert lines == b"" or lines.endswith(b"\n"), "the last line of samples.jsonl is torn"
    samples = [DatasetSample.from_json_line(line) for line in lines.splitlines()]
    assert [s.index for s in samples] == list(range(1, len(samples) + 1))
    for sample in samples:
        data = (directory / sample.image_file).read_bytes()
        assert data.endswith(b"\xff\xd9"), f"{sample.image_file} is not a complete JPEG"
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        assert image is not None and image.shape == (sample.height_px, sample.width_px, 3)
    listed = {s.image_file for s in samples}
    on_disk = {f"images/{p.name}" for p in (directory / "images").iterdir()}
    assert len(on_disk - listed) <= unlisted_allowed, sorted(on_disk - listed)
    return samples


def test_written_samples_read_back_equal(tmp_path: Path) -> None:
    fill_collection(tmp_path, "c", 5)
    with CollectionWriter(tmp_path, "c") as writer:
        written = writer.samples
    collection = read_collection(tmp_path / "c")
    assert collection.samples == written
    assert len(written) == 5 and not collection.torn_tail
    assert_consistent(tmp_path / "c", unlisted_allowed=0)


def test_reopening_drops_a_torn_line_and_an_unlisted_image_and_continues_numbering(
    tmp_path: Path,
) -> None:
    fill_collection(tmp_path, "c", 3)
    directory = tmp_path / "c"
    # What a kill leaves at worst: an image renamed into place but not listed, a temporary
    # file, and (with a torn write) part of a line.
    (directory / "images" / "000004.jpg").write_bytes(b"\xff\xd8 partial")
    (directory / "images" / ".000005.jpg.tmp").write_bytes(b"\xff\xd8")
    with open(directory / "samples.jsonl", "ab") as f:
        f.write(b'{"version":1,"index":4,"ima')
    assert read_collection(directory).torn_tail
    with CollectionWriter(tmp_path, "c") as writer:
        assert writer.count == 3 and writer.next_index == 4
        sample = writer.add(make_frame(9, 9.0).image, **annotation())
    assert sample.index == 4
    assert len(assert_consistent(directory, unlisted_allowed=0)) == 4


def annotation() -> dict[str, object]:
    return {
        "box_px": BoxPx(1, 2, 30, 40),
        "psr": 12.5,
        "capture_time_s": 1.0,
        "frame_id": 7,
        "label": "ball",
    }


def test_a_second_writer_on_the_same_collection_is_refused(tmp_path: Path) -> None:
    with CollectionWriter(tmp_path, "c"), pytest.raises(CollectionError, match="another"):
        CollectionWriter(tmp_path, "c")
    CollectionWriter(tmp_path, "c").close()


def test_a_corrupt_line_in_the_middle_is_reported_not_discarded(tmp_path: Path) -> None:
    fill_collection(tmp_path, "c", 2)
    path = tmp_path / "c" / "samples.jsonl"
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(lines[0] + b"garbage\n" + lines[1])
    with pytest.raises(CollectionError, match="line 2 is not a valid sample"):
        read_collection(tmp_path / "c")
    with pytest.raises(CollectionError, match="line 2"):
        CollectionWriter(tmp_path, "c")
    assert path.read_bytes() == lines[0] + b"garbage\n" + lines[1]


def test_bad_input_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    with CollectionWriter(tmp_path, "c") as writer:
        image = make_frame(0, 0.0).image
        with pytest.raises(ValueError, match="not inside"):
            writer.add(image, **{**annotation(), "box_px": BoxPx(150, 0, 30, 30)})
        with pytest.raises(ValueError, match="label"):
            writer.add(image, **{**annotation(), "label": ""})
        with pytest.raises(ValueError, match="finite"):
            writer.add(image, **{**annotation(), "psr": float("nan")})
        with pytest.raises(ValueError, match="BGR"):
            writer.add(np.zeros((10, 10), np.uint8), **annotation())
        with pytest.raises(ValueError, match="uint8"):
            writer.add(np.zeros((10, 10, 3), np.float32), **annotation())  # type: ignore[arg-type]
        assert writer.count == 0
    assert list((tmp_path / "c" / "images").iterdir()) == []
    assert (tmp_path / "c" / "samples.jsonl").read_bytes() == b""


@pytest.mark.parametrize("name", ["", ".hidden", "a/b", "..", "x" * 101, "a b"])
def test_unsafe_collection_names_are_refused(name: str) -> None:
    with pytest.raises(ValueError, match="collection name"):
        check_collection_name(name)


def test_reading_a_folder_that_is_not_a_collection_says_so(tmp_path: Path) -> None:
    with pytest.raises(CollectionError, match="not a sketchpilot collection"):
        read_collection(tmp_path)


def test_jpeg_encoding_rejects_bad_quality() -> None:
    with pytest.raises(ValueError, match="quality"):
        encode_jpeg(make_frame(0, 0.0).image, 101)


_CHILD = """
import sys, resource, signal
sys.path.insert(0, {src!r})
import numpy as np
from pathlib import Path
from sketchpilot.dataset.store import CollectionWriter
from sketchpilot.errors import CollectionError
from sketchpilot.geometry import BoxPx
limit, noise_from, side = {limit!r}, {noise_from!r}, {side!r}
if limit:
    # A real kernel write failure: the file size limit makes write() fail with EFBIG.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
rng = np.random.default_rng(1)
writer = CollectionWriter(Path({root!r}), "c", jpeg_quality=90)
print("start", writer.next_index, flush=True)
i = 0
while True:
    i += 1
    image = np.full((side, side, 3), 128, np.uint8)
    if noise_from is not None and i >= noise_from:
        n = min(side, 8 * (i - noise_from + 1))
        image[:n] = rng.integers(0, 256, size=(n, side, 3), dtype=np.uint8)
    elif noise_from is None:
        image = rng.integers(0, 256, size=(side, side, 3), dtype=np.uint8)
    try:
        s = writer.add(image, box_px=BoxPx(2, 2, 20, 20), psr=10.0, capture_time_s=i,
                       frame_id=i, label="ball")
    except CollectionError as exc:
        print("error", exc, flush=True)
        sys.exit(3)
    print("wrote", s.index, flush=True)
"""


def run_child(root: Path, *, limit: int = 0, noise_from: int | None = None, side: int = 200) -> str:
    script = _CHILD.format(src=SRC, root=str(root), limit=limit, noise_from=noise_from, side=side)
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 3, proc.stderr
    return proc.stdout


@pytest.mark.slow
def test_sigkill_while_collecting_leaves_only_complete_listed_images(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    script = _CHILD.format(src=SRC, root=str(tmp_path), limit=0, noise_from=None, side=200)
    total = 0
    for _round in range(4):
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        start = proc.stdout.readline().split()
        assert start == ["start", str(total + 1)], "resuming must continue the numbering"
        for _ in range(3 + int(rng.integers(0, 3))):
            assert proc.stdout.readline().startswith("wrote")
        # Kill at a random moment inside the following writes.
        time.sleep(float(rng.uniform(0.0, 0.03)))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        proc.stdout.close()
        assert proc.returncode == -signal.SIGKILL
        total = len(assert_consistent(tmp_path / "c", unlisted_allowed=1))
    assert total >= 12


@pytest.mark.slow
def test_a_full_disk_while_writing_an_image_stops_with_a_clear_error(tmp_path: Path) -> None:
    # Flat grey images are small; from the 4th on, noise makes each JPEG larger until one
    # no longer fits under the 40 kB limit.
    out = run_child(tmp_path, limit=40_000, noise_from=4)
    error = out.strip().splitlines()[-1]
    assert error.startswith("error collection stopped after")
    assert "file size limit" in error and "every image saved before is intact" in error
    written = [line for line in out.splitlines() if line.startswith("wrote")]
    samples = assert_consistent(tmp_path / "c", unlisted_allowed=0)
    assert len(samples) == len(written) >= 4
    assert not [p for p in (tmp_path / "c" / "images").iterdir() if p.name.endswith(".tmp")]


@pytest.mark.slow
def test_a_full_disk_while_appending_a_line_loses_nothing_written_before(
    tmp_path: Path,
) -> None:
    # Small images, and a limit that samples.jsonl reaches within a few lines: the
    # append is cut short part way through a line.
    out = run_child(tmp_path, limit=2_500, noise_from=10_000, side=40)
    assert "error collection stopped" in out and "samples.jsonl line" in out
    written = [line for line in out.splitlines() if line.startswith("wrote")]
    samples = assert_consistent(tmp_path / "c", unlisted_allowed=0)
    assert len(samples) == len(written) >= 3
    # The collection can be read and resumed afterwards.
    with CollectionWriter(tmp_path, "c") as writer:
        assert writer.next_index == len(samples) + 1
    assert json.loads((tmp_path / "c" / "samples.jsonl").read_bytes().splitlines()[-1])
