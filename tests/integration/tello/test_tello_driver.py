"""The Tello driver on real loopback sockets against a small scripted Tello peer (no
simulator): link loss, timeouts, refusals, emergency, the rc stream."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass, field

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.command import Command
from sketchpilot.drone.api import Drone, DroneState
from sketchpilot.drone.tello import TelloConfig, TelloDrone, TelloSessionConfig, open_tello
from sketchpilot.drone.tello.commands import TelloCommandError
from sketchpilot.drone.tello.transport import TelloAddress
from sketchpilot.errors import CommandRejected, CommandTimeout, LinkLost

FLYING_STATE = b"pitch:0;roll:0;yaw:0;vgx:0;vgy:0;vgz:0;tof:110;h:100;bat:80;\r\n"
GROUND_STATE = b"pitch:0;roll:0;yaw:0;vgx:0;vgy:0;vgz:0;tof:10;h:0;bat:80;\r\n"


@dataclass
class ScriptedTello(asyncio.DatagramProtocol):
    """Answers `answer(text)` (None: silence) and streams `state` at 20 Hz after `port`."""

    answer: Callable[[str], bytes | None] = lambda text: b"ok"
    state: bytes | None = GROUND_STATE
    received: list[tuple[float, str]] = field(default_factory=list)
    transport: asyncio.DatagramTransport | None = None
    state_to: tuple[str, int] | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert hasattr(transport, "sendto")
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        text = data.decode()
        self.received.append((time.monotonic(), text))
        if text.startswith("port "):
            self.state_to = (str(addr[0]), int(text.split()[1]))
        if text.startswith("rc ") or text == "emergency":
            return
        reply = self.answer(text)
        if reply is not None and self.transport is not None:
            self.transport.sendto(reply, addr)

    async def stream_state(self) -> None:
        while True:
            await asyncio.sleep(0.05)
            if self.state is not None and self.state_to is not None and self.transport:
                self.transport.sendto(self.state, self.state_to)

    def texts(self) -> list[str]:
        return [text for _, text in self.received]


@asynccontextmanager
async def scripted_tello(peer: ScriptedTello) -> AsyncIterator[int]:
    loop = asyncio.get_running_loop()
    transport, _ = await loop.create_datagram_endpoint(lambda: peer, local_addr=("127.0.0.1", 0))
    streamer = asyncio.create_task(peer.stream_state())
    try:
        yield int(transport.get_extra_info("sockname")[1])
    finally:
        streamer.cancel()
        transport.close()


FAST = TelloConfig(
    session=TelloSessionConfig(reply_timeout_s=0.6, takeoff_timeout_s=1.0, link_timeout_s=0.5),
    video=False,
)


async def connect(port: int, config: TelloConfig = FAST, *, reconnect: bool = True) -> TelloDrone:
    return await open_tello(
        "127.0.0.1",
        command_port=port,
        state_port=0,
        video_port=0,
        clock=WallClock(),
        config=config,
        reconnect=reconnect,
    )


def run(scenario: Callable[[], Awaitable[None]]) -> None:
    asyncio.run(asyncio.wait_for(scenario(), 30))  # type: ignore[arg-type]


def fly(
    peer: ScriptedTello, body: Callable[[TelloDrone], Awaitable[None]], *, reconnect: bool = True
) -> None:
    """Connect a driver to `peer`, run `body` on it, close it."""

    async def scenario() -> None:
        async with scripted_tello(peer) as port:
            drone = await connect(port, reconnect=reconnect)
            try:
                await body(drone)
            finally:
                await drone.close()

    run(scenario)


async def take_off(drone: TelloDrone, peer: ScriptedTello) -> None:
    peer.state = FLYING_STATE
    await drone.takeoff()
    while drone.phase is DroneState.TAKING_OFF:
        await asyncio.sleep(0.01)
    assert drone.phase is DroneState.HOVERING


def test_connect_enters_sdk_mode_and_moves_the_ports_then_telemetry_flows() -> None:
    peer = ScriptedTello()

    async def body(drone: TelloDrone) -> None:
        assert peer.texts()[0] == "command"
        assert peer.texts()[1].startswith("port ")
        telemetry = await asyncio.wait_for(anext(drone.telemetry()), 2)
        assert telemetry.battery_pct == 80.0
        assert telemetry.state is DroneState.LANDED
        await drone.connect()  # again: nothing happens
        assert peer.texts().count("command") == 1
        assert isinstance(drone, Drone)
        with pytest.raises(ValueError, match="Command"):
            drone.send((0.0, 0.5, 0.0, 0.0))  # type: ignore[arg-type]

    fly(peer, body)


def test_without_reconnect_the_streams_end_with_link_lost_when_the_state_stops() -> None:
    peer = ScriptedTello()

    async def body(drone: TelloDrone) -> None:
        stream = drone.telemetry()
        await asyncio.wait_for(anext(stream), 2)
        peer.state = None
        with pytest.raises(LinkLost):
            while True:
                await asyncio.wait_for(anext(stream), 2)
        with pytest.raises(LinkLost):
            await drone.takeoff()
        with pytest.raises(LinkLost):
            drone.send(Command.hover())
        with pytest.raises(LinkLost):
            await anext(drone.frames())

    fly(peer, body, reconnect=False)


def test_after_a_silence_the_driver_reconnects_by_itself_and_flies_no_stale_command() -> None:
    peer = ScriptedTello()

    async def body(drone: TelloDrone) -> None:
        stream = drone.telemetry()
        await take_off(drone, peer)
        drone.send(Command(roll=0.0, pitch=0.5, vz=0.0, yaw_rate=0.0))
        await asyncio.sleep(0.2)
        assert any(t.startswith("rc 0 50 0 0") for t in peer.texts())
        saved, peer.state = peer.state, None  # the Wi-Fi goes silent both ways
        peer.answer = lambda text: None
        while drone.link_lost is None:
            await asyncio.sleep(0.02)
        assert "no state" in str(drone.link_lost)
        before = len(peer.texts())
        drone.send(Command(roll=0.0, pitch=0.5, vz=0.0, yaw_rate=0.0))  # flown? no
        await asyncio.sleep(0.3)
        assert not any(t.startswith("rc") for t in peer.texts()[before:])
        peer.state, peer.answer = saved, ScriptedTello().answer  # it is back
        while drone.link_lost is not None:
            await asyncio.sleep(0.02)
        assert peer.texts().count("command") >= 2
        await asyncio.wait_for(anext(stream), 2)  # the same stream goes on
        after = len(peer.texts())
        drone.send(Command.hover())
        await asyncio.sleep(0.2)
        assert any(t.startswith("rc 0 0 0 0") for t in peer.texts()[after:])
        assert not any(t.startswith("rc 0 50") for t in peer.texts()[after:])

    fly(peer, body)


def test_a_silent_drone_makes_connect_time_out() -> None:
    async def scenario() -> None:
        peer = ScriptedTello(answer=lambda text: None)
        async with scripted_tello(peer) as port:
            drone = TelloDrone(
                TelloAddress("127.0.0.1", port, 0, 0), clock=WallClock(), config=FAST
            )
            with pytest.raises(CommandTimeout, match="'command'"):
                await drone.connect()
            assert peer.texts().count("command") == 3  # sent, then retried twice
            with pytest.raises(CommandRejected, match="closed"):
                await drone.connect()

    run(scenario)


def test_a_refused_takeoff_leaves_the_drone_landed_with_the_reason() -> None:
    peer = ScriptedTello(answer=lambda text: b"error No valid imu" if text == "takeoff" else b"ok")

    async def body(drone: TelloDrone) -> None:
        await drone.takeoff()
        assert drone.phase is DroneState.TAKING_OFF
        while drone.phase is DroneState.TAKING_OFF:
            await asyncio.sleep(0.01)
        assert drone.phase is DroneState.LANDED
        assert isinstance(drone.last_error, TelloCommandError)
        assert drone.last_error.reason == "No valid imu"

    fly(peer, body)


def test_emergency_goes_out_at_once_while_a_takeoff_waits() -> None:
    peer = ScriptedTello(answer=lambda text: None if text == "takeoff" else b"ok")

    async def body(drone: TelloDrone) -> None:
        await drone.takeoff()
        await asyncio.sleep(0.05)
        await drone.emergency()
        await asyncio.sleep(0.05)
        assert peer.texts()[-2:] == ["takeoff", "emergency"]
        assert drone.phase is DroneState.EMERGENCY
        await drone.reset()
        assert drone.phase is DroneState.LANDED

    fly(peer, body)


def test_commands_stream_as_rc_and_expire_to_hover_when_not_refreshed() -> None:
    peer = ScriptedTello()

    async def body(drone: TelloDrone) -> None:
        await take_off(drone, peer)
        start = time.monotonic()
        for _ in range(20):
            drone.send(Command(pitch=0.5, yaw_rate=0.2))
            await asyncio.sleep(0.01)
        assert drone.phase is DroneState.FLYING
        stopped = time.monotonic()
        await asyncio.sleep(1.2)
        rc = [(t, text) for t, text in peer.received if t >= start and "rc" in text]
        moving = [t for t, text in rc if text == "rc 0 50 0 -20"]
        assert len(moving) >= 15  # about one per send()
        hover = [t for t, text in rc if text == "rc 0 0 0 0"]
        assert 3 <= len(hover) <= 6  # streamed for another rc_expiry_s, every 0.1 s
        assert 0.3 < hover[0] - stopped < 1.0  # rc_expiry_s = 0.5 (plus timer lateness)
        assert rc[-1][1] == "rc 0 0 0 0"

    fly(peer, body)


def test_a_lost_takeoff_reply_is_made_good_by_the_height_in_the_state() -> None:
    peer = ScriptedTello(answer=lambda text: None if text == "takeoff" else b"ok")

    async def body(drone: TelloDrone) -> None:
        await drone.takeoff()
        await asyncio.sleep(0.2)
        assert drone.phase is DroneState.TAKING_OFF
        peer.state = FLYING_STATE  # it took off; only the ok was lost
        # At its next send time (a third of its 1 s deadline) the heights say it is up:
        # done, without waiting out the deadline, and not sent again.
        while drone.phase is DroneState.TAKING_OFF:
            await asyncio.sleep(0.02)
        assert drone.phase is DroneState.HOVERING and drone.last_error is None
        await asyncio.sleep(1.0)
        assert drone.phase is DroneState.HOVERING and drone.last_error is None

    fly(peer, body)


def test_land_after_an_emergency_sends_nothing() -> None:
    peer = ScriptedTello()

    async def body(drone: TelloDrone) -> None:
        await take_off(drone, peer)
        await drone.emergency()
        await drone.land()
        await asyncio.sleep(0.05)
        assert "land" not in peer.texts()
        assert drone.phase is DroneState.EMERGENCY

    fly(peer, body)


def test_a_drone_that_reports_the_ground_while_flying_has_landed_by_itself() -> None:
    peer = ScriptedTello()

    async def body(drone: TelloDrone) -> None:
        await take_off(drone, peer)
        peer.state = GROUND_STATE
        await asyncio.sleep(0.4)
        assert drone.phase is DroneState.LANDED

    fly(peer, body)


@pytest.mark.parametrize(
    "kwargs", [{"command_port": 0}, {"state_port": 70000}, {"video_port": -1}, {"host": ""}]
)
def test_bad_addresses_are_rejected_before_any_socket_opens(kwargs: dict[str, object]) -> None:
    async def scenario() -> None:
        with pytest.raises(ValueError):
            await open_tello(clock=WallClock(), **kwargs)  # type: ignore[arg-type]

    run(scenario)
