from __future__ import annotations

import asyncio
import itertools
import json
import math
import resource
import signal
from pathlib import Path

import pytest
from dataset_fakes import HEIGHT_PX, WIDTH_PX, make_frame, telemetry, track
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.dataset.collector import CollectionGate, CollectorParams, DatasetCollector
from sketchpilot.dataset.store import read_collection
from sketchpilot.errors import CollectionError
from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.sim.truth import GroundTruth, ObjectTruth


def kept_times(gate: CollectionGate, times: list[float], psr: float = 20.0) -> list[float]:
    return [t for t in times if gate.decide(t, track(psr), WIDTH_PX, HEIGHT_PX) is not None]


def test_gate_keeps_one_frame_a_second_from_a_30_fps_stream() -> None:
    gate = CollectionGate(CollectorParams())
    times = [i / 30 for i in range(30 * 10)]
    kept = kept_times(gate, times)
    assert len(kept) == 10
    assert all(abs(b - a - 1.0) < 1 / 30 + 1e-9 for a, b in itertools.pairwise(kept))


@pytest.mark.parametrize("rate_hz", [0.2, 2.5, 10.0])
def test_gate_follows_the_configured_rate(rate_hz: float) -> None:
    gate = CollectionGate(CollectorParams(rate_hz=rate_hz))
    kept = kept_times(gate, [i / 100 for i in range(100 * 20)])
    assert len(kept) == round(20 * rate_hz)


def test_gate_skips_frames_below_the_psr_threshold_and_lost_frames() -> None:
    gate = CollectionGate(CollectorParams(psr_threshold=8.0))
    assert gate.decide(0.0, track(psr=7.9), WIDTH_PX, HEIGHT_PX) is None
    assert gate.decide(0.1, track(psr=30.0, ok=False), WIDTH_PX, HEIGHT_PX) is None
    assert gate.decide(0.2, track(psr=8.0), WIDTH_PX, HEIGHT_PX) is not None


def test_gate_keeps_the_first_good_frame_after_a_bad_spell() -> None:
    gate = CollectionGate(CollectorParams())
    assert gate.decide(0.0, track(), WIDTH_PX, HEIGHT_PX) is not None
    for t in (1.0, 1.5, 2.0):
        assert gate.decide(t, track(psr=3.0), WIDTH_PX, HEIGHT_PX) is None
    assert gate.decide(2.2, track(), WIDTH_PX, HEIGHT_PX) is not None
    assert gate.decide(2.9, track(), WIDTH_PX, HEIGHT_PX) is None
    assert gate.decide(3.2, track(), WIDTH_PX, HEIGHT_PX) is not None


def test_gate_clips_the_box_and_refuses_a_target_mostly_out_of_the_image() -> None:
    gate = CollectionGate(CollectorParams())
    clipped = gate.decide(0.0, track(box=BoxPx(-10, 10, 40, 40)), WIDTH_PX, HEIGHT_PX)
    assert clipped == BoxPx(0, 10, 30, 40)
    gate.reset()
    assert gate.decide(5.0, track(box=BoxPx(145, 10, 40, 40)), WIDTH_PX, HEIGHT_PX) is None
    assert gate.decide(6.0, track(box=BoxPx(500, 10, 40, 40)), WIDTH_PX, HEIGHT_PX) is None


def test_gate_refuses_time_going_backwards() -> None:
    gate = CollectionGate(CollectorParams())
    gate.decide(5.0, track(), WIDTH_PX, HEIGHT_PX)
    with pytest.raises(ValueError, match="backwards"):
        gate.decide(4.0, track(), WIDTH_PX, HEIGHT_PX)
    with pytest.raises(ValueError, match="finite"):
        gate.decide(math.nan, track(), WIDTH_PX, HEIGHT_PX)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rate_hz": 0.1}, "0.2-10"),
        ({"rate_hz": 11.0}, "0.2-10"),
        ({"rate_hz": math.inf}, "0.2-10"),
        ({"psr_threshold": -1.0}, "PSR"),
        ({"psr_threshold": math.nan}, "PSR"),
        ({"min_inside_fraction": 0.0}, "min_inside_fraction"),
        ({"jpeg_quality": 0}, "quality"),
    ],
)
def test_collector_params_refuse_values_out_of_range(
    kwargs: dict[str, float], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        CollectorParams(**kwargs)  # type: ignore[arg-type]


def test_collector_writes_kept_frames_with_telemetry_truth_and_bearing(tmp_path: Path) -> None:
    collector = DatasetCollector(tmp_path, CollectorParams(rate_hz=2.0))
    collector.start("run-1", "ball")
    ball = ObjectTruth("ball", "ball", BoxPx(40, 30, 50, 40), True, (2.0, 0.0, 1.0), 2.0, 0.25)
    for i in range(30):
        t = i / 10
        truth = GroundTruth(i, t, Pose(0.0, 0.0, 1.0, 0.25), (ball,))
        collector.offer(
            t, make_frame(i, t), track(), telemetry=telemetry(t), truth=truth, target_name="ball"
        )
    assert collector.status().count == 6
    directory = collector.stop()
    assert directory == tmp_path / "run-1"
    assert not collector.active
    samples = read_collection(directory).samples
    assert [s.index for s in samples] == [1, 2, 3, 4, 5, 6]
    assert [s.frame_id for s in samples] == [0, 5, 10, 15, 20, 25]
    first = samples[0]
    assert first.label == "ball" and first.target_bearing_rad == 0.25
    assert first.truth_pose == Pose(0.0, 0.0, 1.0, 0.25)
    assert first.telemetry == telemetry(0.0)
    coco = json.loads((directory / "annotations.json").read_text())
    assert len(coco["images"]) == 6


def test_collector_ignores_frames_when_not_started_and_refuses_a_second_start(
    tmp_path: Path,
) -> None:
    collector = DatasetCollector(tmp_path)
    assert collector.offer(0.0, make_frame(0, 0.0), track()) is None
    with pytest.raises(ValueError, match="label"):
        collector.start("a", "  ")
    with pytest.raises(ValueError, match="collection name"):
        collector.start("../escape", "ball")
    collector.start("a", "ball")
    with pytest.raises(CollectionError, match="already collecting"):
        collector.start("b", "ball")
    with pytest.raises(ValueError, match="no object named"):
        truth = GroundTruth(0, 0.0, Pose(0, 0, 1, 0), ())
        collector.offer(0.0, make_frame(0, 0.0), track(), truth=truth, target_name="ball")
    collector.stop()
    collector.stop()


def test_collector_resumes_a_collection_and_continues_numbering(tmp_path: Path) -> None:
    for run in range(2):
        collector = DatasetCollector(tmp_path)
        collector.start("ball", "ball")
        for i in range(3):
            collector.offer(float(i), make_frame(i, float(i), seed=run), track())
        collector.stop()
    samples = read_collection(tmp_path / "ball").samples
    assert [s.index for s in samples] == [1, 2, 3, 4, 5, 6]


def test_offer_async_writes_in_a_worker_thread(tmp_path: Path) -> None:
    collector = DatasetCollector(tmp_path)
    collector.start("async", "ball")

    async def fly() -> list[int]:
        kept = []
        for i in range(5):
            sample = await collector.offer_async(float(i), make_frame(i, float(i)), track())
            if sample is not None:
                kept.append(sample.index)
        return kept

    assert asyncio.run(fly()) == [1, 2, 3, 4, 5]
    collector.stop()


def test_a_full_disk_stops_the_collector_and_says_why(tmp_path: Path) -> None:
    collector = DatasetCollector(tmp_path)
    collector.start("full", "ball")
    assert collector.offer(0.0, make_frame(0, 0.0), track()) is not None
    # A real failing write(): lower this process's file size limit below one image for
    # the next save only (the soft limit can always be raised back).
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (4096, hard))
    try:
        with pytest.raises(CollectionError, match="file size limit"):
            collector.offer(1.0, make_frame(1, 1.0), track())
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)
    status = collector.status()
    assert not status.active and status.count == 1
    assert status.failure is not None and "every image saved before is intact" in status.failure
    assert collector.offer(2.0, make_frame(2, 2.0), track()) is None
    collector.stop()
    assert [s.index for s in read_collection(tmp_path / "full").samples] == [1]
    assert sorted(p.name for p in (tmp_path / "full" / "images").iterdir()) == ["000001.jpg"]


@given(
    rate_hz=st.floats(0.2, 10.0),
    gaps_s=st.lists(st.floats(0.001, 0.5), min_size=1, max_size=200),
    psrs=st.lists(st.floats(0.0, 40.0), min_size=200, max_size=200),
)
def test_the_gate_never_keeps_more_than_the_rate_allows(
    rate_hz: float, gaps_s: list[float], psrs: list[float]
) -> None:
    gate = CollectionGate(CollectorParams(rate_hz=rate_hz))
    t, kept = 0.0, []
    for gap, psr in zip(gaps_s, psrs, strict=False):
        t += gap
        if gate.decide(t, track(psr), WIDTH_PX, HEIGHT_PX) is not None:
            kept.append(t)
            assert psr >= 8.0
    assert len(kept) <= (kept[-1] - kept[0]) * rate_hz + 1 + 1e-9 if kept else True
    # Never two kept frames closer than half a period (less the half-millisecond slack).
    assert all(b - a >= 0.5 / rate_hz - 1e-3 for a, b in itertools.pairwise(kept))
