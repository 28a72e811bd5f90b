"""Dataset collection and flight-log costs, against their unavoidable parts.

Measured in one process, interleaved so that both sides share the machine's load:

- collector: `CollectionWriter.add` of a 640x360 frame (JPEG encode, temporary file,
  fsync, rename, folder fsync, samples.jsonl append and fsync) against `cv2.imencode`
  of the same frame alone;
- flight log: one `FlightLog.log_command` / `log_telemetry` / `log_track` (JSON encode,
  MCAP record, flush to the OS) against `json.dumps` of the same payload alone, and a
  thumbnail (resize, encode, base64);
- report: reading the log of a simulated 3-minute flight and drawing its report.

It prints p50 and p99 times and the ratios. The collector runs in a worker thread in a
flight, so its fsyncs never stall the 100 Hz loop; the flight log runs in the loop.

    python bench/dataset_log.py [--n N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from sketchpilot.command import Command
from sketchpilot.dataset.codec import command_to_json, telemetry_to_json
from sketchpilot.dataset.store import CollectionWriter
from sketchpilot.drone.api import DroneState, Frame, Telemetry
from sketchpilot.geometry import BoxPx
from sketchpilot.log.mcap import FlightLog
from sketchpilot.log.messages import CommandSource, LoggedTrack, track_to_json
from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.report import write_report
from sketchpilot.vision.tracker import TrackResult


def timed(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return (time.perf_counter() - start) * 1e3


def summary(name: str, ms: list[float]) -> float:
    p50 = statistics.median(ms)
    p99 = float(np.percentile(ms, 99))
    print(f"  {name:<34} p50 {p50:8.3f} ms   p99 {p99:8.3f} ms")
    return p50


def frame_image(rng: np.random.Generator) -> np.ndarray:
    # A textured scene: smooth gradients plus noise, JPEG-sized like a camera frame.
    y, x = np.mgrid[0:360, 0:640]
    base = np.stack([(x / 3) % 256, (y / 2) % 256, ((x + y) / 4) % 256], axis=2)
    noise = rng.normal(0, 12, size=base.shape)
    return np.clip(base + noise, 0, 255).astype(np.uint8)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=200, help="repetitions per measure")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    image = frame_image(rng)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        print(f"collector, {args.n} frames of 640x360:")
        encode, add = [], []
        with CollectionWriter(root, "bench") as writer:
            for i in range(args.n):
                encode.append(
                    timed(lambda: cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 95]))
                )
                add.append(
                    timed(
                        lambda i=i: writer.add(
                            image,
                            box_px=BoxPx(200, 100, 120, 90),
                            psr=20.0,
                            capture_time_s=float(i),
                            frame_id=i,
                            label="ball",
                            telemetry=Telemetry(float(i), DroneState.FLYING, 80.0, 1.0),
                        )
                    )
                )
        base = summary("cv2.imencode alone", encode)
        full = summary("CollectionWriter.add", add)
        print(f"  ratio add / encode: {full / base:.2f}")

        print(f"flight log, {args.n * 10} messages of each kind:")
        log_path = root / "bench.mcap"
        frame = Frame(0, 0.0, image)
        result = TrackResult(BoxPx(200, 100, 120, 90), 20.0, True, (260.0, 145.0))
        with FlightLog(log_path) as flight:
            for kind in ("command", "telemetry", "track"):
                dumps, logged = [], []
                for i in range(args.n * 10):
                    t = i / 100
                    tel = Telemetry(t, DroneState.FLYING, 80.0, 1.0)
                    if kind == "command":
                        payload: object = {"source": "pilot", **command_to_json(Command(0.1))}
                        call: Callable[[], object] = lambda t=t: flight.log_command(  # noqa: E731
                            t, Command(0.1), CommandSource.PILOT
                        )
                    elif kind == "telemetry":
                        payload = telemetry_to_json(tel)
                        call = lambda t=t, tel=tel: flight.log_telemetry(t, tel)  # noqa: E731
                    else:
                        payload = track_to_json(LoggedTrack(i, result))
                        call = lambda t=t, i=i: flight.log_track(t, i, result)  # noqa: E731
                    dumps.append(timed(lambda p=payload: json.dumps(p)))
                    logged.append(timed(call))
                b = summary(f"json.dumps of a {kind}", dumps)
                f = summary(f"FlightLog.log_{kind}", logged)
                print(f"  ratio log / dumps: {f / b:.2f}")
            thumbs = [
                timed(lambda i=i: flight.log_thumbnail(i * 0.5, frame)) for i in range(args.n)
            ]
            summary("FlightLog.log_thumbnail (kept)", thumbs)

        print("report of a 3-minute flight (30 Hz telemetry and track, 100 Hz commands):")
        long_log = root / "long.mcap"
        with FlightLog(long_log) as flight:
            for i in range(180 * 100):
                t = i / 100
                flight.log_command(t, Command(pitch=0.2), CommandSource.PILOT)
                if i % 3 == 0:
                    flight.log_telemetry(
                        t, Telemetry(t, DroneState.FLYING, 80.0, 1.0, yaw_rad=t / 10, vx_m_s=0.3)
                    )
                    flight.log_track(t, i, result)
        size_mb = long_log.stat().st_size / 1e6
        read_ms = timed(lambda: read_flight_log(long_log))
        record = read_flight_log(long_log)
        report_ms = timed(lambda: write_report(record, root / "report"))
        print(f"  log size {size_mb:.1f} MB, read {read_ms:.0f} ms, report {report_ms:.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
