from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from log_fakes import DURATION_S, RATE_HZ, write_synthetic_flight
from mcap.reader import make_reader

from sketchpilot.command import Command
from sketchpilot.errors import FlightLogError
from sketchpilot.log.mcap import FlightLog
from sketchpilot.log.messages import SCHEMAS, CommandSource, EventKind, FlightEvent
from sketchpilot.log.reader import read_flight_log, repair_flight_log

SRC = str(Path(__file__).resolve().parents[3] / "src")
ALL_CHANNELS = ("commands", "telemetry", "tracks", "events", "samples", "truths", "targets",
                "thumbnails")  # fmt: skip


def test_a_closed_flight_log_reads_back_with_every_channel(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    write_synthetic_flight(path)
    record = read_flight_log(path)
    assert record.complete
    assert record.metadata["drone"] == "sim"
    for name in ALL_CHANNELS:
        assert getattr(record, name), f"no {name} in the log"
    frames = round(DURATION_S * RATE_HZ) + 1
    assert len(record.telemetry) == len(record.truths) == len(record.tracks) == frames
    assert len(record.commands) == 3 * frames
    assert record.commands[0].value.command == Command(pitch=0.4)
    assert record.commands[0].value.source is CommandSource.PILOT
    assert len(record.samples) == 8
    # Thumbnails at about 2 Hz, each a small readable JPEG.
    assert abs(len(record.thumbnails) - 2 * DURATION_S) <= 1
    jpeg = record.thumbnails[0].value.jpeg
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (180, 320, 3)
    kinds = [e.value.kind for e in record.events]
    assert kinds.count(EventKind.MODE) == 3 and EventKind.CRASH in kinds
    assert record.start_s == 0.0 and record.end_s == pytest.approx(DURATION_S + 0.02)


def test_a_closed_flight_log_is_a_standard_mcap_file_with_json_schemas(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    write_synthetic_flight(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.topic for c in summary.channels.values()}
        assert topics == set(SCHEMAS)
        assert all(c.message_encoding == "json" for c in summary.channels.values())
        assert all(s.encoding == "jsonschema" for s in summary.schemas.values())
        names = {s.name for s in summary.schemas.values()}
        assert "foxglove.CompressedImage" in names
        count = sum(1 for _ in reader.iter_messages(topics=["/telemetry"]))
    assert count == round(DURATION_S * RATE_HZ) + 1


def test_a_log_cut_at_any_byte_still_reads_what_came_before(tmp_path: Path) -> None:
    path = tmp_path / "flight.mcap"
    with FlightLog(path) as log:
        for i in range(50):
            log.log_command(i / 100, Command(roll=i / 100), CommandSource.AUTOPILOT)
    data = path.read_bytes()
    cut_path = tmp_path / "cut.mcap"
    seen = []
    for cut in range(len(data) - 1, len(data) // 2, -37):
        cut_path.write_bytes(data[:cut])
        record = read_flight_log(cut_path)
        seen.append(len(record.commands))
        rolls = [c.value.command.roll for c in record.commands]
        assert rolls == [i / 100 for i in range(len(rolls))]
    assert seen == sorted(seen, reverse=True) and seen[0] == 50 and seen[-1] < 50


_CHILD = f"""
import sys
sys.path.insert(0, {SRC!r})
from pathlib import Path
import numpy as np
from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Frame, Telemetry
from sketchpilot.log.mcap import FlightLog
from sketchpilot.log.messages import CommandSource, EventKind, FlightEvent
log = FlightLog(Path(sys.argv[1]))
image = np.zeros((120, 160, 3), np.uint8)
i = 0
while True:
    t = i / 100
    log.log_command(t, Command(yaw_rate=0.1), CommandSource.SAFETY)
    log.log_telemetry(t, Telemetry(t, DroneState.FLYING, 80.0, 1.0))
    log.log_thumbnail(t, Frame(i, t, image))
    if i % 10 == 0:
        log.log_event(t, FlightEvent(EventKind.INFO, "tick " + str(i)))
    if i == 300:
        print("ready", flush=True)
    i += 1
"""


@pytest.mark.slow
def test_a_flight_killed_with_sigkill_leaves_a_readable_log(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path)], stdout=subprocess.PIPE)
    assert proc.stdout is not None
    assert proc.stdout.readline() == b"ready\n"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    with open(path, "rb") as f, pytest.raises(Exception):  # noqa: B017
        # MCAP's indexed reader needs the footer a kill never wrote...
        list(make_reader(f).iter_messages())
    # ...ours does not.
    record = read_flight_log(path)
    assert not record.complete
    assert len(record.commands) >= 300 and len(record.telemetry) >= 300
    assert len(record.events) >= 30 and len(record.thumbnails) >= 6
    times = [c.time_s for c in record.commands]
    assert times == [i / 100 for i in range(len(times))]
    # The repaired copy is a complete file that MCAP's own reader indexes.
    fixed = tmp_path / "fixed.mcap"
    count = repair_flight_log(path, fixed)
    with open(fixed, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None
        assert sum(1 for _ in reader.iter_messages()) == count
    assert read_flight_log(fixed).complete


def test_flight_log_refuses_bad_input(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    log = FlightLog(path)
    with pytest.raises(ValueError, match=">= 0"):
        log.log_command(-1.0, Command(), CommandSource.PILOT)
    with pytest.raises(ValueError, match=">= 0"):
        log.log_command(math.nan, Command(), CommandSource.PILOT)
    log.close()
    log.close()
    with pytest.raises(FlightLogError, match="closed"):
        log.log_command(1.0, Command(), CommandSource.PILOT)
    with pytest.raises(FlightLogError, match="never overwritten"):
        FlightLog(path)
    with pytest.raises(ValueError, match="thumbnail rate"):
        FlightLog(tmp_path / "g.mcap", thumbnail_hz=0)
    with pytest.raises(ValueError, match="mode event"):
        FlightEvent(EventKind.MODE, "no mode")


def test_reading_a_file_that_is_not_a_flight_log_says_so(tmp_path: Path) -> None:
    path = tmp_path / "notes.mcap"
    path.write_bytes(b"these are not the bytes you are looking for")
    with pytest.raises(FlightLogError, match="not an MCAP flight log"):
        read_flight_log(path)
    with pytest.raises(FlightLogError, match="cannot read"):
        read_flight_log(tmp_path / "missing.mcap")


_FULL_CHILD = f"""
import resource, signal, sys
sys.path.insert(0, {SRC!r})
from pathlib import Path
from sketchpilot.command import Command
from sketchpilot.errors import FlightLogError
from sketchpilot.log.mcap import FlightLog
from sketchpilot.log.messages import CommandSource
# A real kernel write failure: past the file size limit, write() fails with EFBIG.
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
log = FlightLog(Path(sys.argv[1]))
i = 0
try:
    while True:
        log.log_command(i / 100, Command(pitch=0.1), CommandSource.PILOT)
        i += 1
except FlightLogError as exc:
    print(i, exc, flush=True)
try:
    log.log_command(i / 100, Command(), CommandSource.PILOT)
except FlightLogError as exc:
    print("again", exc, flush=True)
log.close()
print("closed", flush=True)
"""


@pytest.mark.slow
def test_a_full_disk_stops_the_log_and_keeps_what_was_written(tmp_path: Path) -> None:
    path = tmp_path / "full.mcap"
    proc = subprocess.run(
        [sys.executable, "-c", _FULL_CHILD, str(path)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    first, again, closed = proc.stdout.splitlines()
    written = int(first.split()[0])
    assert "stopped" in first and "File too large" in first
    assert again.startswith("again") and closed == "closed"
    record = read_flight_log(path)
    assert not record.complete
    assert len(record.commands) == written > 100


def test_flight_log_paths_are_named_by_utc_start_and_never_reused(tmp_path: Path) -> None:
    from datetime import UTC, datetime, timedelta, timezone

    from sketchpilot.log.mcap import flight_log_path

    start = datetime(2026, 5, 1, 14, 30, 5, tzinfo=timezone(timedelta(hours=2)))
    first = flight_log_path(tmp_path, start, "study2")
    assert first == tmp_path / "logs" / "2026-05-01T12-30-05Z-study2.mcap"
    FlightLog(first).close()
    assert flight_log_path(tmp_path, start, "study2").name == "2026-05-01T12-30-05Z-study2-2.mcap"
    with pytest.raises(ValueError, match="time zone"):
        flight_log_path(tmp_path, datetime(2026, 5, 1), "x")
    with pytest.raises(ValueError, match="log name"):
        flight_log_path(tmp_path, datetime(2026, 5, 1, tzinfo=UTC), "../x")
