"""A fleet of real processes for the tests: one ground station, drone nodes.

Each process runs `python -m sketchpilot` in a session of its own (so that killing it
takes its simulator child along), logs to a file, and binds loopback or namespace
addresses only. `prefix` runs a command in a network namespace (`ip netns exec NS`).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any
from urllib.error import URLError
from urllib.request import Request, urlopen

TOKEN = "fleet-test-token-7"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Proc:
    def __init__(
        self, args: Sequence[str], log: Path, cwd: Path, prefix: Sequence[str] = ()
    ) -> None:
        self.log = log
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self._file = log.open("w")
        self.popen = subprocess.Popen(
            [*prefix, sys.executable, "-m", "sketchpilot", *args],
            cwd=cwd,
            env=env,
            stdout=self._file,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def signal(self, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.popen.pid, sig)

    def stop(self, timeout_s: float = 20.0) -> None:
        if self.popen.poll() is None:
            self.signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.popen.wait(10)
        # Whatever is left of its group (a simulator child) goes too.
        self.signal(signal.SIGKILL)
        self._file.close()

    def kill(self) -> None:
        self.signal(signal.SIGKILL)
        self.popen.wait(10)

    def text(self) -> str:
        return self.log.read_text(errors="replace")


class Fleet:
    """A ground station on `web_port` and Zenoh `zenoh_listen`, and its nodes."""

    def __init__(
        self, tmp: Path, *, web_port: int | None = None, zenoh_port: int | None = None
    ) -> None:
        self.tmp = tmp
        self.web_port = web_port or free_port()
        self.zenoh_port = zenoh_port or free_port()
        self.ground: Proc | None = None
        self.nodes: dict[str, Proc] = {}
        self._runs = 0

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.zenoh_port}"

    @property
    def base(self) -> str:
        return f"http://127.0.0.1:{self.web_port}"

    @property
    def link(self) -> str:
        return f"{self.base}/?token={TOKEN}"

    def start_ground(self, listen: Sequence[str] = (), prefix: Sequence[str] = ()) -> Proc:
        self._runs += 1
        args = [
            "serve",
            "--fleet",
            "--host",
            "127.0.0.1",
            "--port",
            str(self.web_port),
            "--token",
            TOKEN,
        ]
        for endpoint in listen or (self.endpoint,):
            args += ["--zenoh-listen", endpoint]
        self.ground = Proc(args, self.tmp / f"ground-{self._runs}.log", self.tmp, prefix)
        return self.ground

    def start_node(
        self,
        name: str,
        connect: Sequence[str] = (),
        prefix: Sequence[str] = (),
        land_after_s: float = 60.0,
    ) -> Proc:
        args = [
            "node",
            "--drone",
            "sim",
            "--sim-quick",
            "--name",
            name,
            "--land-after",
            str(land_after_s),
        ]
        for endpoint in connect or (self.endpoint,):
            args += ["--zenoh-connect", endpoint]
        args += ["--data", str(self.tmp / name)]
        proc = self.nodes[name] = Proc(args, self.tmp / f"{name}.log", self.tmp, prefix)
        return proc

    def get(self, path: str) -> Any:
        request = Request(f"{self.base}{path}", headers={"Authorization": f"Bearer {TOKEN}"})
        with urlopen(request, timeout=5) as response:
            return json.load(response)

    def links(self) -> dict[str, str]:
        try:
            return {d["name"]: d["link"] for d in self.get("/api/fleet")["drones"]}
        except (URLError, OSError, ValueError):
            return {}

    def wait(self, check: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not check():
            if time.monotonic() > deadline:
                logs = "\n".join(f"--- {p.log.name}\n{p.text()[-3000:]}" for p in self._procs())
                raise AssertionError(f"{what}: not within {timeout_s:g} s\n{logs}")
            time.sleep(0.1)

    def state(self, name: str) -> dict[str, Any]:
        state: dict[str, Any] = self.get(f"/d/{name}/api/state")
        return state

    def _procs(self) -> list[Proc]:
        return [p for p in (self.ground, *self.nodes.values()) if p is not None]

    def stop(self) -> None:
        for proc in self._procs():
            proc.stop()
