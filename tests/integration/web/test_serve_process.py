"""`sketchpilot serve` as a user runs it: a real process, stopped by a service manager."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# (SIGINT ignored: as a shell that starts sketchpilot in the background leaves it)
@pytest.mark.parametrize("sigint", ["default", "ignored"])
def test_sigterm_stops_serve_cleanly_releasing_the_simulator(tmp_path: Path, sigint: str) -> None:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "sketchpilot", "serve", "--port", "0", "--token", "t0ken-for-tests"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_ignore_sigint if sigint == "ignored" else None,
    )
    try:
        assert proc.stdout is not None
        deadline = time.monotonic() + 60
        url = ""
        while time.monotonic() < deadline and not url:
            line = proc.stdout.readline()
            if not line:
                break
            if "token=" in line:
                url = line.strip()
        assert url.startswith("http://127.0.0.1:"), url
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # Stopped as Ctrl-C stops it: asyncio cancels the serve, which lands and returns 0;
    # where SIGINT is ignored, the KeyboardInterrupt's 130.
    assert proc.returncode == (0 if sigint == "default" else 130), proc.returncode
    assert "Traceback" not in stderr, stderr
    assert "leaked" not in stderr, stderr
