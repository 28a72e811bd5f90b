"""sketchpilot's Tello driver against the Tello emulator and the real simulator, on
loopback UDP with ephemeral ports."""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import Awaitable, Callable

import av
import pytest
from tello_rig import pose_of, running_emulator, wait_for

from sketchpilot.clock import WallClock
from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.sim import SimDrone
from sketchpilot.drone.tello import TelloConfig, TelloSessionConfig, open_tello
from sketchpilot.drone.tello.state import parse_state
from sketchpilot.errors import LinkLost
from sketchpilot.sim.emulate.tello import TelloEmulator, TelloEmulatorConfig, tello_sim_config

pytestmark = pytest.mark.slow


def test_the_driver_takes_off_flies_forward_sees_video_and_lands() -> None:
    async def scenario() -> None:
        clock = WallClock()
        async with running_emulator(clock, auto_land_s=1.0) as (emulator, sim):
            config = TelloConfig(session=TelloSessionConfig(keepalive_interval_s=0.3))
            drone = await open_tello(
                "127.0.0.1",
                command_port=emulator.port,
                state_port=0,
                video_port=0,
                clock=clock,
                config=config,
            )
            try:
                await run_flight(drone, emulator, sim)
            finally:
                await drone.close()

    asyncio.run(asyncio.wait_for(scenario(), 90))


async def run_flight(drone: object, emulator: TelloEmulator, sim: SimDrone) -> None:
    from sketchpilot.drone.tello import TelloDrone

    assert isinstance(drone, TelloDrone)
    # Video: frames arrive and decode to the Tello's 960x720.
    frame = await asyncio.wait_for(anext(drone.frames()), 10)
    assert frame.image.shape == (720, 960, 3)
    assert frame.image.std() > 5  # a rendered room, not a blank image
    telemetry = await asyncio.wait_for(anext(drone.telemetry()), 5)
    assert telemetry.state is DroneState.LANDED
    assert telemetry.battery_pct > 50

    await drone.takeoff()
    assert drone.phase is DroneState.TAKING_OFF
    await wait_for(lambda: drone.phase is DroneState.HOVERING, 15, "the take-off's ok")
    assert pose_of(sim).z_m > 0.5
    # The state stream (10 Hz) shows the height soon after.
    await wait_for(
        lambda: (t := drone.last_telemetry) is not None and t.altitude_m > 0.5,
        2,
        "the height in the state stream",
    )

    # Idle in the air for longer than the emulator's auto-land time: the keep-alive
    # holds it up.
    await asyncio.sleep(1.5)
    assert emulator.auto_landings == 0
    assert drone.phase is DroneState.HOVERING

    # Forward: rc b > 0 moves the drone along its heading in the ground truth.
    start = pose_of(sim)
    for _ in range(75):
        drone.send(Command(pitch=0.6))
        await asyncio.sleep(0.02)
    assert drone.phase is DroneState.FLYING
    drone.send(Command.hover())
    end = pose_of(sim)
    dx, dy = end.x_m - start.x_m, end.y_m - start.y_m
    along = dx * math.cos(start.yaw_rad) + dy * math.sin(start.yaw_rad)
    across = -dx * math.sin(start.yaw_rad) + dy * math.cos(start.yaw_rad)
    assert along > 0.3, (along, across)
    assert abs(across) < 0.5 * along
    fresh = drone.last_telemetry
    assert fresh is not None and fresh.vx_m_s > 0.1  # FLU: forward is +x

    await drone.land()
    await wait_for(lambda: drone.phase is DroneState.LANDED, 20, "the landing's ok")
    assert pose_of(sim).z_m < 0.3
    assert drone.video_errors == 0


class RawTello:
    """A minimal third-party client: plain blocking-free UDP, no sketchpilot code."""

    def __init__(self, port: int) -> None:
        self.command = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.command.bind(("127.0.0.1", 0))
        self.command.connect(("127.0.0.1", port))
        self.command.setblocking(False)

    async def ask(self, text: str, timeout_s: float = 5.0) -> str:
        loop = asyncio.get_running_loop()
        await loop.sock_sendall(self.command, text.encode())
        data = await asyncio.wait_for(loop.sock_recv(self.command, 2048), timeout_s)
        return data.decode()

    def close(self) -> None:
        self.command.close()


def test_the_emulator_answers_as_a_tello_and_lands_by_itself_after_silence() -> None:
    async def scenario() -> None:
        clock = WallClock()
        state_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        state_sock.bind(("127.0.0.1", 0))
        state_sock.setblocking(False)
        video_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        video_sock.bind(("127.0.0.1", 0))
        video_sock.setblocking(False)
        ports = {
            "state_port": state_sock.getsockname()[1],
            "video_port": video_sock.getsockname()[1],
        }
        async with running_emulator(clock, auto_land_s=1.0, **ports) as (emulator, sim):
            client = RawTello(emulator.port)
            try:
                await check_video_as_a_plain_h264_stream(client, video_sock)
                await check_replies_and_auto_land(client, state_sock, emulator, sim)
            finally:
                client.close()
                state_sock.close()
                video_sock.close()

    asyncio.run(asyncio.wait_for(scenario(), 90))


async def check_video_as_a_plain_h264_stream(client: RawTello, video_sock: socket.socket) -> None:
    """What the official Tello_Video sample does: join datagrams until a short one, feed
    the bytes to a stock H.264 parser and decoder."""
    assert await client.ask("takeoff") == "error"  # not in SDK mode yet
    assert await client.ask("command") == "ok"
    assert await client.ask("streamon") == "ok"
    loop = asyncio.get_running_loop()
    codec = av.CodecContext.create("h264", "r")
    sizes: list[int] = []
    images = []
    buffer = b""
    while len(images) < 5:
        datagram = await asyncio.wait_for(loop.sock_recv(video_sock, 2048), 5)
        sizes.append(len(datagram))
        buffer += datagram
        if len(datagram) < 1460:
            for packet in codec.parse(buffer):
                images += [f.to_ndarray(format="bgr24") for f in codec.decode(packet)]
            buffer = b""
    assert await client.ask("streamoff") == "ok"
    assert max(sizes) == 1460
    assert images[0].shape == (720, 960, 3)
    assert sizes[:2] != [1460, 1460]  # SPS and PPS come first, each on its own


async def loop_send(client: RawTello, data: bytes) -> None:
    await asyncio.get_running_loop().sock_sendall(client.command, data)


async def check_replies_and_auto_land(
    client: RawTello, state_sock: socket.socket, emulator: TelloEmulator, sim: SimDrone
) -> None:
    ask: Callable[[str], Awaitable[str]] = client.ask
    assert await ask("land") == "error"  # on the ground
    assert await ask("forward 50") == "error"
    assert (await ask("battery?")).isdigit()
    assert await ask("sdk?") == "20"
    assert await ask("speed 200") == "error"
    assert await ask("speed 50") == "ok"
    assert await ask("speed?") == "50.0"
    assert await ask("flip l") == "error Not supported"
    assert await ask("dance") == "unknown command: dance"
    # Bad arguments are refused, and nothing a client sends stops the emulator.
    for bad in ("speed fast", "speed", "port 0 0", "port 1 2 3", "battery? now", "land x"):
        assert (await ask(bad)).startswith(("error", "unknown command")), bad
    await loop_send(client, b"\xff\xfe\x00garbage")
    await loop_send(client, b"rc 500 0 0 0")
    await loop_send(client, b"rc a b c d")
    await loop_send(client, b"   ")
    assert (await ask("battery?")).isdigit()  # still answering

    loop = asyncio.get_running_loop()
    state = parse_state(await asyncio.wait_for(loop.sock_recv(state_sock, 2048), 2))
    assert state.height_m == 0.0 and state.mission_pad is not None

    assert await ask("takeoff", timeout_s=15) == "ok"
    assert await ask("takeoff") == "error"  # already flying
    assert pose_of(sim).z_m > 0.5

    # Relative moves are flown on the ground truth and answered when done.
    before = pose_of(sim)
    assert await ask("speed 100") == "ok"
    assert await ask("forward 50", timeout_s=15) == "ok"
    after = pose_of(sim)
    moved = math.hypot(after.x_m - before.x_m, after.y_m - before.y_m)
    assert moved == pytest.approx(0.5, abs=0.1)
    assert await ask("forward 5") == "out of range"
    assert await ask("cw 90", timeout_s=15) == "ok"
    turned = math.remainder(pose_of(sim).yaw_rad - after.yaw_rad, 2 * math.pi)
    assert turned == pytest.approx(-math.pi / 2, abs=math.radians(6))  # clockwise

    # Emergency: the motors stop and it falls; a Tello may take off again after it.
    assert await ask("emergency") == "ok"
    await wait_for(lambda: pose_of(sim).z_m < 0.3, 10, "the fall")
    assert await ask("takeoff", timeout_s=15) == "ok"
    assert pose_of(sim).z_m > 0.5
    # Now silence: the emulator must land by itself after auto_land_s.
    await wait_for(lambda: emulator.auto_landings == 1, 5, "the auto-land")
    await wait_for(lambda: pose_of(sim).z_m < 0.3, 15, "the drone on the ground")
    await wait_for(
        lambda: sim.last_telemetry is not None and sim.last_telemetry.state is DroneState.LANDED,
        5,
        "the simulator's landed state",
    )
    # The state stream says so too: h is 0 once it is down.
    while True:  # drop the datagrams queued during the flight
        try:
            state_sock.recv(2048)
        except BlockingIOError:
            break
    fresh = parse_state(await asyncio.wait_for(loop.sock_recv(state_sock, 2048), 2))
    assert fresh.height_m == 0.0
    assert fresh.tof_m == pytest.approx(0.1)


def test_a_taken_command_port_is_a_clear_error_before_the_simulator_starts() -> None:
    async def scenario() -> None:
        taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        taken.bind(("127.0.0.1", 0))
        try:
            clock = WallClock()
            sim = SimDrone(tello_sim_config(160, 120), clock=clock, paced=True)
            config = TelloEmulatorConfig(command_port=taken.getsockname()[1])
            emulator = TelloEmulator(sim, clock=clock, config=config)
            with pytest.raises(LinkLost, match=r"cannot listen on 127\.0\.0\.1"):
                await emulator.start()
            assert sim.child_pid is None  # no simulator process was started
        finally:
            taken.close()

    asyncio.run(asyncio.wait_for(scenario(), 20))
