"""The emulator flown by a client written to the protocol alone, in node-ar-drone's manner.

The client below uses none of sketchpilot's driver: hand-written AT strings with
sequence numbers from 0, REF without the SDK's always-on bits, a one-byte navdata wake,
no CONFIG_IDS and no FTRIM. Its received navdata is checked with the same parser that
checks real captures.
"""

from __future__ import annotations

import asyncio
import math
import socket
import struct
import time
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager

import pytest

from sketchpilot.drone.ardrone.navdata import ArdroneState, CtrlState, Navdata, parse_navdata
from sketchpilot.drone.ardrone.pave import PaveParser
from sketchpilot.drone.sim import SimDrone

Rig = tuple[SimDrone, object, object]

pytestmark = pytest.mark.slow


def f2i(value: float) -> int:
    return int(struct.unpack("<i", struct.pack("<f", value))[0])


class RawClient:
    def __init__(self, port_base: int) -> None:
        self.at = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.nav = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.nav.bind(("127.0.0.1", 0))
        self.nav.setblocking(False)
        self.at_addr = ("127.0.0.1", port_base + 6)
        self.nav_addr = ("127.0.0.1", port_base + 4)
        self.seq = 0
        self.last: Navdata | None = None

    def send(self, *commands: str) -> None:
        text = ""
        for command in commands:
            name, _, args = command.partition(",")
            text += f"AT*{name}={self.seq}{',' + args if args else ''}\r"
            self.seq += 1
        self.at.sendto(text.encode("ascii"), self.at_addr)

    def drain(self) -> None:
        while True:
            try:
                data = self.nav.recv(4096)
            except BlockingIOError:
                return
            self.last = parse_navdata(data)

    def close(self) -> None:
        self.at.close()
        self.nav.close()


def test_a_client_written_to_the_protocol_takes_off_turns_and_is_landed_by_the_watchdog(
    emulated_ardrone: Callable[..., AbstractAsyncContextManager[Rig]],
) -> None:
    async def main() -> None:
        async with emulated_ardrone() as (sim, emulator, _):
            client = RawClient(emulator.ports.port_base)
            try:
                await fly_then_fall_silent(client, sim)
            finally:
                client.close()

    asyncio.run(main())


async def every_30_ms(client: RawClient, duration_s: float, *commands: str) -> None:
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        client.send(*commands)
        await asyncio.sleep(0.03)
    client.drain()


async def fly_then_fall_silent(client: RawClient, sim: SimDrone) -> None:
    client.nav.sendto(b"\x01", client.nav_addr)
    await asyncio.sleep(0.3)
    client.drain()
    assert client.last is not None and client.last.bootstrap
    client.send("CTRL,5,0", 'CONFIG,"general:navdata_demo","TRUE"')
    await asyncio.sleep(0.3)
    client.drain()
    assert client.last is not None and client.last.demo is not None
    assert ArdroneState.NAVDATA_DEMO in client.last.state
    assert ArdroneState.COMMAND in client.last.state  # the CONFIG's ACK
    client.send("CTRL,5,0")
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline:  # take-off: the REF bit held, as a level
        await every_30_ms(client, 0.3, "REF,512", "PCMD,0,0,0,0,0")
        demo = client.last.demo
        if demo is not None and demo.major in (CtrlState.HOVERING, CtrlState.FLYING):
            break
    assert client.last.demo is not None
    assert client.last.demo.major in (CtrlState.HOVERING, CtrlState.FLYING)
    assert ArdroneState.FLY in client.last.state
    truth = sim.last_truth
    assert truth is not None and truth.pose.z_m > 0.7
    yaw0 = truth.pose.yaw_rad

    def turned_rad() -> float:
        truth = sim.last_truth
        assert truth is not None
        return math.remainder(truth.pose.yaw_rad - yaw0, 2 * math.pi)

    # Yaw -0.8 is counter-clockwise seen from above: positive yaw in the world.
    deadline = time.monotonic() + 5.0
    while turned_rad() < 0.4:
        assert turned_rad() > -0.05 and time.monotonic() < deadline
        await every_30_ms(client, 0.1, "REF,512", f"PCMD,1,0,0,0,{f2i(-0.8)}")
    # The client goes silent: watchdog bit, then com lost and hover, then landing.
    silent = time.monotonic()
    await asyncio.sleep(0.5)
    client.drain()
    assert ArdroneState.COM_WATCHDOG in client.last.state
    await asyncio.sleep(2.0)
    client.drain()
    assert ArdroneState.COM_LOST in client.last.state
    landing_started_s: float | None = None
    while time.monotonic() - silent < 20.0:
        await asyncio.sleep(0.05)
        client.drain()
        major = client.last.demo.major if client.last.demo is not None else None
        if major is CtrlState.TRANS_LANDING and landing_started_s is None:
            landing_started_s = time.monotonic()
        if major is CtrlState.LANDED:
            break
    assert client.last.demo is not None and client.last.demo.major is CtrlState.LANDED
    # Hover for the 2 s of the link watchdog, 2 s more, then land.
    assert landing_started_s is not None
    # (timed from just after the last command, sent up to one 30 ms period before.)
    assert 3.9 <= landing_started_s - silent < 5.0
    truth = sim.last_truth
    assert truth is not None and truth.pose.z_m < 0.15


def test_plain_tcp_readers_get_pave_frames_from_an_idr_frame_and_the_config_text(
    emulated_ardrone: Callable[..., AbstractAsyncContextManager[Rig]],
) -> None:
    async def main() -> None:
        async with emulated_ardrone() as (_, emulator, _clock):
            reader, writer = await asyncio.open_connection("127.0.0.1", emulator.ports.video)
            parser = PaveParser()
            frames = []
            deadline = time.monotonic() + 5.0
            while len(frames) < 10 and time.monotonic() < deadline:
                frames += parser.feed(await asyncio.wait_for(reader.read(65536), 5.0))
            writer.close()
            # AT*CTRL=<s>,4,0 asks for the configuration on the control port.
            reader, writer = await asyncio.open_connection("127.0.0.1", emulator.ports.control)
            client = RawClient(emulator.ports.port_base)
            try:
                await asyncio.sleep(0.05)
                # Sequence number 0 is at or below the drone's counter: it is dropped.
                client.send("COMWDG", 'CONFIG,"control:altitude_max","2500"', "CTRL,4,0")
                text = b""
                while b"video:video_codec" not in text:
                    text += await asyncio.wait_for(reader.read(4096), 5.0)
            finally:
                client.close()
                writer.close()
            assert b"control:altitude_max = 2500\n" in text
            assert b"general:navdata_demo = FALSE\n" in text
        assert len(frames) >= 10
        first = frames[0].header
        assert first.frame_type == 1 and first.header1_size > 0 and first.header2_size > 0
        assert frames[0].payload[:5] == b"\0\0\0\x01\x67"  # SPS first, as a real drone
        assert (first.display_width, first.display_height) == (640, 360)
        assert first.encoded_stream_height == 368
        numbers = [f.header.frame_number for f in frames]
        assert numbers == sorted(numbers)
        assert parser.bytes_skipped == 0

    asyncio.run(main())
