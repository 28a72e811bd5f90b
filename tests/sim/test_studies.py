"""The paper's studies in the simulator, flown by the scripted pilots through the real
web server (loopback, token, WebSocket), on simulated time.

The runs use --quick (a 320 x 180 camera at 15 fps): the same flights for a fraction
of the CPU, so that the 180 s of study 3 cost seconds.
"""

from __future__ import annotations

import asyncio
import io
import json
import multiprocessing
import os
import signal
from pathlib import Path
from typing import Any

import pytest

from sketchpilot.cli import main
from sketchpilot.clock import SimClock
from sketchpilot.dataset.store import read_collection
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import SketchpilotError
from sketchpilot.log.messages import CommandSource, EventKind
from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.report import flight_metrics
from sketchpilot.studies.cli import quick_config
from sketchpilot.studies.cockpit import Cockpit
from sketchpilot.studies.runner import StudyResult, run_study, run_study_sync
from sketchpilot.studies.study import load_study, parse_study
from sketchpilot.web.auth import Auth
from sketchpilot.web.cli import ServeOptions, serve


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, Any]:
    assert main(["study", "run", *args, "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    result: dict[str, Any] = json.loads(out[-1])
    return result


@pytest.mark.slow
def test_study2_with_the_sketch_pilot_reaches_every_target_without_a_crash(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result = run_cli(
        capsys, "study2", "--pilot", "sketch", "--ideal", "--quick", "--data", str(tmp_path)
    )
    assert result["targets_total"] == 3
    assert result["targets_reached"] == 3, result
    assert result["crashes"] == 0 and result["completed"] and result["end"] == "done"
    times = [t["reached_s"] for t in result["targets"]]
    assert [t["name"] for t in result["targets"]] == ["fire_alarm", "ball", "start"]
    assert times == sorted(times) and 0 < result["duration_s"] == times[-1] < 180
    # The run's log is what `sketchpilot report` reads: the same targets, no crash.
    log = Path(result["log"])
    assert log.parent == tmp_path / "logs" and log.suffix == ".mcap"
    record = read_flight_log(log)
    assert record.complete
    metrics = flight_metrics(record)
    assert metrics.targets_reached == 3 and metrics.crashes == 0
    assert {t.name for t in metrics.targets} == {"fire_alarm", "ball", "start"}
    assert [m.value.name for m in record.targets] == ["fire_alarm", "ball", "start"]
    selected = [e for e in record.events if e.value.kind is EventKind.TARGET_SELECTED]
    assert len(selected) >= 2  # the sketch pilot drew boxes around both objects
    sources = {c.value.source for c in record.commands}
    assert {CommandSource.PILOT, CommandSource.AUTOPILOT} <= sources
    assert result["distance_m"] == pytest.approx(metrics.distance_m)
    report = Path(result["report"])
    assert (report / "flight_path.png").stat().st_size > 10_000
    assert json.loads((report / "metrics.json").read_text())["targets_reached"] == 3


@pytest.mark.slow
@pytest.mark.timeout(360)  # 180 simulated seconds: about 30 s on a quiet 2-core machine
def test_study3_with_the_sketch_pilot_collects_60_images_covering_half_the_views(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result = run_cli(
        capsys, "study3", "--pilot", "sketch", "--ideal", "--quick", "--data", str(tmp_path)
    )
    assert result["crashes"] == 0 and result["end"] == "time limit"
    assert result["duration_s"] == pytest.approx(180.0, abs=0.1)
    assert result["images"] >= 60, result
    assert result["coverage"] >= 0.5, result
    record = read_flight_log(Path(result["log"]))
    assert len(record.samples) == result["images"]
    assert any(e.value.kind is EventKind.MODE and e.value.mode == "orbit" for e in record.events)
    collections = [p.parent for p in tmp_path.glob("*/samples.jsonl")]
    assert len(collections) == 1
    samples = read_collection(collections[0]).samples
    assert len(samples) == result["images"]
    assert {s.label for s in samples} == {"soccer ball"}


# Study 2's first leg only: fly to the fire alarm and face it.
ALARM = {"name": "alarm", "time_limit_s": 60, "targets": [{"kind": "face", "object": "fire_alarm"}]}


def fly_alarm(tmp_path: Path, pilot: str, seed: int) -> StudyResult:
    return run_study_sync(
        parse_study(ALARM), pilot, seed=seed, data_dir=tmp_path, sim_config=quick_config(),
        report=False,
    )  # fmt: skip


@pytest.mark.slow
def test_a_run_and_its_whole_log_repeat_exactly_for_its_seed(tmp_path: Path) -> None:
    runs = [fly_alarm(tmp_path / str(i), "sketch", seed=0) for i in range(2)]
    first, second = (r.to_json() for r in runs)
    for result in (first, second):
        result.pop("log")
        result.pop("report")
    assert first == second and first["targets_reached"] == 1
    logs = [read_flight_log(r.log) for r in runs if r.log is not None]
    assert len(logs) == 2
    for channel in ("commands", "telemetry", "tracks"):
        a, b = (getattr(record, channel) for record in logs)
        assert len(a) > 100 and a == b, channel


@pytest.mark.slow
def test_the_joystick_novice_flies_one_axis_at_a_time_without_assistance(tmp_path: Path) -> None:
    result = fly_alarm(tmp_path, "joystick", seed=2)
    assert result.pilot == "joystick" and result.images == 0 and result.log is not None
    record = read_flight_log(result.log)
    kinds = {e.value.kind for e in record.events}
    assert EventKind.TARGET_SELECTED not in kinds
    assert {e.value.mode for e in record.events if e.value.kind is EventKind.MODE} == {"manual"}
    assert CommandSource.AUTOPILOT not in {c.value.source for c in record.commands}
    # A beginner moves one stick axis at a time (the others only waver), and every axis
    # gets its turn over the flight.
    piloted = [c.value.command for c in record.commands if c.value.source is CommandSource.PILOT]
    moving = [c for c in piloted if sum(abs(v) for v in c.as_tuple()) > 0.1]
    assert len(moving) > 20
    single = [
        c
        for c in moving
        if max(abs(v) for v in c.as_tuple()) >= 0.8 * sum(abs(v) for v in c.as_tuple())
    ]
    assert len(single) > 0.8 * len(moving)
    used = {max(range(4), key=lambda i: abs(c.as_tuple()[i])) for c in single}
    assert len(used) >= 3


def flown(data_dir: Path) -> bool:
    """The run's log shows some flight (the reader takes a log still being written)."""
    logs = list((data_dir / "logs").glob("*.mcap"))
    return bool(logs) and len(read_flight_log(logs[0]).telemetry) >= 20


@pytest.mark.slow
def test_a_simulator_that_dies_mid_run_ends_it_with_a_clear_error(tmp_path: Path) -> None:
    async def scenario() -> None:
        run = asyncio.create_task(
            run_study(load_study("study2"), "sketch", data_dir=tmp_path, sim_config=quick_config())
        )
        while not flown(tmp_path):
            assert not run.done()
            await asyncio.sleep(0.05)
        (child,) = multiprocessing.active_children()
        os.kill(child.pid or 0, signal.SIGKILL)
        with pytest.raises(SketchpilotError, match="simulator"):
            await asyncio.wait_for(run, 60)

    asyncio.run(scenario())
    (log,) = (tmp_path / "logs").glob("*.mcap")
    assert read_flight_log(log).telemetry  # what was flown stays readable


@pytest.mark.slow
def test_serve_writes_a_log_per_flight_that_the_report_reads(tmp_path: Path) -> None:
    async def scenario() -> None:
        clock = SimClock()
        drone = SimDrone(quick_config(), clock=clock, paced=False)
        clock.set_advance(drone.advance_to)
        options = ServeOptions("127.0.0.1", 0, Auth("serve-log-token"), 0.5, tmp_path)
        ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
        handle = DroneHandle(drone)
        server = asyncio.create_task(
            serve(handle, options, clock, out=io.StringIO(), on_ready=ready.set_result)
        )
        link = await asyncio.wait_for(ready, 60)
        ticker = asyncio.create_task(clock.run())
        cockpit = Cockpit(link, clock, lambda: drone.last_truth)
        await cockpit.open()
        try:
            for _ in range(2):  # two flights: take off, fly forward, land
                cockpit.button("takeoff")
                for _ in range(60):
                    await cockpit.tick()
                cockpit.translate(0.3, 0.0)
                for _ in range(20):
                    await cockpit.tick()
                cockpit.release()
                cockpit.button("land")
                for _ in range(80):
                    await cockpit.tick()
        finally:
            await cockpit.close()
            server.cancel()
            await asyncio.gather(server, return_exceptions=True)
            ticker.cancel()
            await asyncio.gather(ticker, return_exceptions=True)

    asyncio.run(scenario())
    logs = sorted((tmp_path / "logs").glob("*-flight*.mcap"))
    assert len(logs) == 2
    for log in logs:
        record = read_flight_log(log)
        assert record.complete
        assert record.telemetry and record.truths and record.thumbnails
        sources = {c.value.source for c in record.commands}
        assert CommandSource.PILOT in sources
        kinds = [e.value.kind for e in record.events]
        assert EventKind.TAKEOFF in kinds and kinds[-1] is EventKind.LAND
        metrics = flight_metrics(record)
        assert metrics.crashes == 0 and metrics.distance_m > 0.5


@pytest.mark.slow
def test_study1s_circuit_is_flown_with_the_strokes_alone_and_landed_at_the_goal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result = run_cli(
        capsys, "study1", "--pilot", "sketch", "--condition", "strokes", "--ideal", "--quick",
        "--data", str(tmp_path),
    )  # fmt: skip
    assert result["condition"] == "strokes"
    assert [t["name"] for t in result["targets"]] == [
        "take off", "past the table", "round the cabinet", "goal", "landing",
    ]  # fmt: skip
    assert result["targets_reached"] == 5 and result["crashes"] == 0, result
    record = read_flight_log(Path(result["log"]))
    assert EventKind.TARGET_SELECTED not in {e.value.kind for e in record.events}
