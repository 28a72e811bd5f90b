"""djitellopy (PyPI 2.5.0, installed by `make test`) flies the Tello emulator the way its
users do, in the orders users start things in: the client first, the drone first, a
second run after the first quit, a client that dies in flight (the drone's auto-land
brings it down) and a new one that takes over, that one through a bad Wi-Fi link (20%
loss each way, 40 +- 20 ms; the netfault relays are in front of the drone throughout,
clean before).

Each run is a process of its own (tests/clients/python/tello_flight.py): djitellopy
keeps its sockets and threads at module level. Ground truth is the simulator's.
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from tello_rig import pose_of, running_emulator

from sketchpilot.clock import WallClock
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.sim import SimDrone
from sketchpilot.netfault import LinkFaults, open_tello_link

pytestmark = pytest.mark.slow

SCRIPT = Path(__file__).resolve().parents[2] / "clients" / "python" / "tello_flight.py"


@pytest.fixture(scope="module", autouse=True)
def djitellopy() -> None:
    try:
        import djitellopy  # noqa: F401
    except ImportError:
        pytest.fail("djitellopy is not installed: run `make test` (it installs the clients)")


def free_udp_ports(count: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(count)]
    for sock in socks:
        sock.bind(("127.0.0.1", 0))
    ports = [int(sock.getsockname()[1]) for sock in socks]
    for sock in socks:
        sock.close()
    return ports


class Client:
    """One run of tello_flight.py."""

    def __init__(self, process: asyncio.subprocess.Process) -> None:
        self.process = process
        self.lines: list[dict[str, Any]] = []

    @classmethod
    async def start(cls, command_port: int, ports: list[int], mode: str) -> Client:
        local, state, video = ports
        process = await asyncio.create_subprocess_exec(
            sys.executable,
            str(SCRIPT),
            "127.0.0.1",
            str(command_port),
            str(local),
            str(state),
            str(video),
            mode,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.DEVNULL,
        )
        return cls(process)

    async def expect(self, event: str, timeout_s: float) -> dict[str, Any]:
        assert self.process.stdout is not None
        deadline = time.monotonic() + timeout_s
        while True:
            raw = await asyncio.wait_for(
                self.process.stdout.readline(), max(0.01, deadline - time.monotonic())
            )
            assert raw, f"the client exited before {event!r}: {self.lines}"
            line: dict[str, Any] = json.loads(raw)
            self.lines.append(line)
            if line["event"] == event:
                return line

    def kill(self) -> None:
        if self.process.returncode is None:
            self.process.kill()


async def full_flight(client: Client, sim: SimDrone, *, video: bool = True) -> None:
    connected = await client.expect("connected", 30)
    assert 0 < connected["battery"] <= 100  # its state parser
    airborne = await client.expect("airborne", 30)
    assert airborne["height_cm"] > 30
    start = pose_of(sim)
    done = await client.expect("forward_done", 30)
    moved = pose_of(sim)
    dx, dy = moved.x_m - start.x_m, moved.y_m - start.y_m
    assert dx * math.cos(start.yaw_rad) + dy * math.sin(start.yaw_rad) > 0.3  # forward 50 cm
    if video:
        assert done["frame_shape"][2] == 3 and done["frame_std"] > 5  # PyAV decoded a picture
    await client.expect("landed", 30)
    assert await asyncio.wait_for(client.process.wait(), 30) == 0
    assert pose_of(sim).z_m < 0.2


def test_djitellopy_flies_the_emulator_in_every_order_users_start_things() -> None:
    async def scenario() -> None:
        clock = WallClock()
        drone_port, *ports = free_udp_ports(4)
        link = await open_tello_link(
            LinkFaults(), clock=clock, client_state_port=ports[1], client_video_port=ports[2]
        )
        command_port = link.relay_commands(("127.0.0.1", drone_port))
        # 1. The client first: its `command` goes out before the drone is up.
        first = await Client.start(command_port, ports, "flight")
        clients = [first]
        await first.expect("started", 20)
        await asyncio.sleep(1.0)
        async with running_emulator(
            clock,
            command_port=drone_port,
            state_port=link.state_port,
            video_port=link.video_port,
            auto_land_s=3.0,  # the Tello's 15 s, shorter for a shorter test
        ) as (emulator, sim):
            try:
                await full_flight(first, sim)
                # 2. A second run after the first one quit (the drone was up first for
                # it) dies in flight: the drone lands by itself.
                dying = await Client.start(command_port, ports, "hover")
                clients.append(dying)
                await dying.expect("airborne", 30)
                dying.kill()
                killed = time.monotonic()
                while sim.last_telemetry is None or (
                    sim.last_telemetry.state is not DroneState.LANDED
                ):
                    assert time.monotonic() - killed < 20, "the drone did not land by itself"
                    await asyncio.sleep(0.05)
                assert emulator.auto_landings >= 1
                # 3. A new client takes over and flies, through a lossy link. Without
                # the video: djitellopy's frame reader thread ends at the first
                # undecodable packet (PyAV's InvalidDataError is not caught there),
                # which 20% loss makes within seconds. And with these seeded losses no
                # take-off or landing reply is lost: djitellopy sends a take-off again
                # 20 s later, which a drone in the air answers error (see README).
                link.set_faults(LinkFaults.wifi(loss=0.2, delay_s=0.04, jitter_s=0.02))
                taker = await Client.start(command_port, ports, "blind")
                clients.append(taker)
                await full_flight(taker, sim, video=False)
                assert link.counts("up").dropped > 0 and link.counts("down").dropped > 0
            finally:
                for client in clients:
                    client.kill()
                await link.close()

    asyncio.run(asyncio.wait_for(scenario(), 170))
