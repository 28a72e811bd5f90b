"""`sketchpilot emulate ardrone` as a user runs it: a separate process, flown by the driver."""

from __future__ import annotations

import asyncio
import os
import random
import signal
import socket
import subprocess
import sys
import time

import pytest

from sketchpilot.cli import main
from sketchpilot.clock import WallClock
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.ardrone import open_ardrone
from sketchpilot.errors import LinkLost

# `python -m sketchpilot`, with Ctrl-C's SIGINT handled as in a terminal: a suite run as a
# background job (`make test &`) has SIGINT ignored, and its children inherit that.
IN_A_TERMINAL = (
    "import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "runpy.run_module('sketchpilot', run_name='__main__', alter_sys=True)"
)


def emulate(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", IN_A_TERMINAL, "emulate", "ardrone", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--port-base", "70000"], "--port-base must be in"),
        (["--port-base", "-3"], "--port-base must be in"),
        (["--sim-seed", "-1"], "--sim-seed must not be negative"),
        (["--host", ""], "host must be an address"),
    ],
)
def test_bad_options_exit_with_status_2_and_one_line(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["emulate", "ardrone", *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_the_driver_flies_the_emulator_command_and_loses_the_link_when_it_stops() -> None:
    rng = random.Random()
    for _attempt in range(5):
        port_base = rng.randrange(30000, 60000, 10)
        process = emulate("--port-base", str(port_base))
        assert process.stdout is not None
        line = process.stdout.readline()  # blocks until it prints its ports, or exits
        if "AR.Drone emulator on 127.0.0.1" in line:
            break
        process.wait(timeout=30)
    else:
        pytest.fail("the emulator never started on a free port")
    assert f"UDP {port_base + 6}" in line and f"TCP {port_base + 5}" in line

    async def fly() -> float:
        drone = await open_ardrone("127.0.0.1", port_base=port_base, clock=WallClock())
        try:
            await drone.takeoff()
            deadline = time.monotonic() + 10
            async for telemetry in drone.telemetry():
                if telemetry.state is DroneState.TAKING_OFF or time.monotonic() > deadline:
                    break
            assert drone.last_telemetry is not None
            assert drone.last_telemetry.state is DroneState.TAKING_OFF
            process.send_signal(signal.SIGINT)
            stopped = time.monotonic()
            while drone.link_lost is None:  # it says so, and tries to reconnect
                session = drone.session
                assert time.monotonic() - stopped < 20, (
                    "no link loss 20 s after the emulator stopped: "
                    f"phase {session.phase if session else None}, emulator {process.poll()}"
                )
                await asyncio.sleep(0.02)
            took_s = time.monotonic() - stopped
            with pytest.raises(LinkLost):
                await drone.takeoff()
            return took_s
        finally:
            await drone.close()

    try:
        assert asyncio.run(fly()) < 2.5
        assert process.wait(timeout=15) in (0, 130)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        if process.stdout is not None:
            process.stdout.close()
        if process.stderr is not None:
            process.stderr.close()


def test_a_taken_port_fails_at_once_with_status_1(capsys: pytest.CaptureFixture[str]) -> None:
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind(("127.0.0.1", 0))
    port_base = blocker.getsockname()[1] - 6  # its port is the emulator's AT port
    try:
        if not 1 <= port_base <= 65526:
            pytest.skip("the free port found is too low to be an AT port")
        started = time.monotonic()
        assert main(["emulate", "ardrone", "--port-base", str(port_base)]) == 1
        assert time.monotonic() - started < 5.0  # the simulator was never started
    finally:
        blocker.close()
    err = capsys.readouterr().err
    assert "cannot listen" in err and str(port_base + 6) in err
