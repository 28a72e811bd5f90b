"""node-ar-drone (the `ar-drone` package on npm, installed by `make test`) flies the
AR.Drone emulator the way its users do, in the orders users start things in.

The client is a script of the library's own calls (tests/clients/node); it parses the
navdata and the PaVE video with the library's parsers and prints what it saw. Ground
truth comes from the simulator behind the emulator.
"""

from __future__ import annotations

import asyncio
import json
import random
import shutil
import time
from pathlib import Path
from typing import Any

import pytest
from ardrone_rig import forward_m, pose_of

from sketchpilot.clock import WallClock
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.ardrone import ArdronePorts
from sketchpilot.drone.sim import SimDrone
from sketchpilot.netfault import LinkFaults, open_ardrone_link
from sketchpilot.sim.emulate.ardrone import ArdroneEmulator, EmulatorConfig

pytestmark = pytest.mark.slow

CLIENTS = Path(__file__).resolve().parents[2] / "clients" / "node"
NODE = shutil.which("node")


@pytest.fixture(scope="module", autouse=True)
def node_ar_drone() -> None:
    if NODE is None:
        pytest.skip("needs Node.js (node) for the npm AR.Drone client")
    if not (CLIENTS / "node_modules" / "ar-drone").is_dir():
        pytest.fail(f"node-ar-drone is not installed: run `make test` (npm ci in {CLIENTS})")


class NodeClient:
    """One run of tests/clients/node/ardrone_flight.js."""

    def __init__(self, process: asyncio.subprocess.Process) -> None:
        self.process = process
        self.lines: list[dict[str, Any]] = []

    @classmethod
    async def start(cls, ports: ArdronePorts, mode: str) -> NodeClient:
        assert NODE is not None
        process = await asyncio.create_subprocess_exec(
            NODE,
            str(CLIENTS / "ardrone_flight.js"),
            "127.0.0.1",
            str(ports.navdata),
            str(ports.video),
            str(ports.at),
            mode,
            stdout=asyncio.subprocess.PIPE,
            cwd=CLIENTS,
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
            assert line["event"] != "timeout", self.lines
            if line["event"] == event:
                return line

    async def exit_code(self) -> int:
        await self.expect("exit", 10)
        return await asyncio.wait_for(self.process.wait(), 10)

    def kill(self) -> None:
        if self.process.returncode is None:
            self.process.kill()


async def full_flight(client: NodeClient, sim: SimDrone, *, demo: bool | None) -> None:
    """Take off, forward, land: checked against the simulator's ground truth.

    demo: the client gets demo navdata from the start (it asked for it once the drone
    was up); None: not known."""
    airborne = await client.expect("airborne", 30)
    assert airborne["flying_bit"] == 1  # its parser reads the state bits
    assert pose_of(sim).z_m > 0.5
    start = pose_of(sim)
    done = await client.expect("forward_done", 10)
    assert forward_m(start, pose_of(sim)) > 0.2  # front(0.3) for 1.5 s went forward
    if demo:
        assert airborne["how"] == "hovering event", client.lines
        assert airborne["state"] == "CTRL_HOVERING"
        assert done["altitude_m"] > 0.5  # and the demo option
    landed = await client.expect("landed", 30)
    if demo:
        assert landed["state"] == "CTRL_LANDED"
    assert await client.exit_code() == 0
    while pose_of(sim).z_m > 0.2:  # down, by the client's land()
        await asyncio.sleep(0.1)
    seen = client.lines[-1]
    assert seen["navdata"] > 30
    assert seen["frames"] >= 10 and seen["keyframes"] >= 1  # its PaVE parser's frames
    assert seen["frame_size"] == [640, 360]


def free_port_base() -> ArdronePorts:
    return ArdronePorts(random.Random().randrange(20000, 60000, 10))


def test_node_ar_drone_flies_the_emulator_in_every_order_users_start_things(
    tmp_path: Path,
) -> None:
    async def scenario() -> None:
        clock = WallClock()
        sim = SimDrone(clock=clock, paced=True)
        await sim.connect()
        ports = free_port_base()
        # 1. The client first: it is already sending when the drone comes up.
        first = await NodeClient.start(ports, "flight")
        emulator = ArdroneEmulator(
            sim,
            clock=clock,
            # A shorter watchdog than the drone's 2 s + 2 s, for a shorter test.
            config=EmulatorConfig(port_base=ports.port_base, link_timeout_s=1.0, land_after_s=1.0),
        )
        clients = [first]
        try:
            await asyncio.sleep(1.0)
            await emulator.start()
            # node-ar-drone asked for demo navdata before the drone was up: it may
            # get only the headers of bootstrap navdata, as from a real drone just
            # booted, until its request is repeated.
            await full_flight(first, sim, demo=None)
            # 2. The drone first, idle for longer than its watchdog; a second run of
            # the client after the first one quit, over a lossy, slow link.
            await asyncio.sleep(2.5)
            wifi = LinkFaults.wifi(loss=0.2, delay_s=0.04, jitter_s=0.02)
            link, relayed = await open_ardrone_link(emulator.ports, wifi, clock=clock, seed=3)
            try:
                second = await NodeClient.start(relayed, "flight")
                clients.append(second)
                # Its one request for demo navdata (node-ar-drone sends it once, and
                # gives up without an ACK) may be lost too: headers only, then.
                await full_flight(second, sim, demo=None)
                assert link.counts("up").dropped > 0 and link.counts("down").dropped > 0
            finally:
                await link.close()
            # 3. A client dies in flight: the drone's watchdog lands it.
            third = await NodeClient.start(ports, "hover")
            clients.append(third)
            await third.expect("airborne", 30)
            third.kill()
            killed = time.monotonic()
            while sim.last_telemetry is None or sim.last_telemetry.state is not DroneState.LANDED:
                assert time.monotonic() - killed < 15, "the watchdog did not land the drone"
                await asyncio.sleep(0.05)
            assert time.monotonic() - killed > 1.0  # it hovered for the link timeout first
            # 4. A new client takes over: it takes off (holding the bit from its first
            # REF, as the others did), flies forward on demo navdata and lands.
            fourth = await NodeClient.start(ports, "flight")
            clients.append(fourth)
            await full_flight(fourth, sim, demo=True)
        finally:
            for client in clients:
                client.kill()
            await emulator.close()
            await sim.close()

    asyncio.run(asyncio.wait_for(scenario(), 170))
