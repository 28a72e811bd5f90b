"""The `stick` message (continuous sticks, as a joystick pilot sends) through the real
server on loopback: every axis at once, the speed limit, the dead man and the stop (after
either, the stick must be centred before it flies again)."""

from __future__ import annotations

import asyncio
import json
from typing import Any

import pytest
from aiohttp.test_utils import TestClient, TestServer

from sketchpilot.clock import FakeClock
from sketchpilot.command import Command
from sketchpilot.web.app import compose
from sketchpilot.web.auth import Auth
from sketchpilot.web.messages import InvalidMessage, StickMsg, encode, parse_client_message
from web_fakes import FakeDrone, bare_station

TOKEN = "stick-token-0123456789"


def stick(roll: float, pitch: float, vz: float, yaw_rate: float) -> str:
    return json.dumps(
        {"type": "stick", "roll": roll, "pitch": pitch, "vz": vz, "yaw_rate": yaw_rate}
    )


def test_a_stick_message_survives_a_round_trip_and_bad_ones_are_refused() -> None:
    message = StickMsg(0.1, -1.0, 0.0, 0.75)
    assert parse_client_message(encode(message)) == message
    with pytest.raises(InvalidMessage, match="between -1 and 1"):
        parse_client_message(stick(0.0, 1.5, 0.0, 0.0))
    with pytest.raises(InvalidMessage, match="lacks yaw_rate"):
        parse_client_message('{"type": "stick", "roll": 0, "pitch": 0, "vz": 0}')
    with pytest.raises(InvalidMessage, match="must be a number"):
        parse_client_message('{"type": "stick", "roll": true, "pitch": 0, "vz": 0, "yaw_rate": 0}')


def test_sticks_fly_every_axis_scaled_by_the_speed_limit_and_stop_like_strokes() -> None:
    async def scenario() -> list[Any]:
        clock = FakeClock(10.0)
        drone = FakeDrone(clock)
        await drone.connect()
        station = compose(bare_station(drone, clock), Auth(TOKEN))
        client = TestClient(TestServer(station.app, host="127.0.0.1", port=0))
        await client.start_server()
        flown: list[Any] = []
        try:
            ws = await client.ws_connect("/ws", headers={"Authorization": f"Bearer {TOKEN}"})

            async def send(text: str) -> Command:
                await ws.send_str(text)
                await ws.send_str('{"type": "ping", "t_ms": 1}')
                while (await ws.receive_json()).get("type") != "pong":
                    pass
                return station.loop.tick(clock.now_s())

            flown.append(await send(stick(0.2, -0.6, 0.4, 1.0)))
            clock.advance(0.5)  # not resent: the dead man lets go
            flown.append(station.loop.tick(clock.now_s()))
            flown.append(await send(stick(0.2, -0.6, 0.4, 1.0)))  # expired: stays dead
            flown.append(await send(stick(0.0, 0.0, 0.0, 0.0)))  # centred
            flown.append(await send(stick(0.2, -0.6, 0.4, 1.0)))
            flown.append(await send('{"type": "button", "action": "stop"}'))
            flown.append(await send(stick(0.2, -0.6, 0.4, 1.0)))  # held through the stop
            flown.append(await send(stick(0.0, 0.0, 0.0, 0.0)))  # centred
            flown.append(await send(stick(0.0, 1.0, 0.0, 0.0)))  # flies again
            await ws.close()
        finally:
            await client.close()
            await drone.close()
        return flown

    flown = asyncio.run(scenario())
    assert flown[0] == Command(roll=0.1, pitch=-0.3, vz=0.2, yaw_rate=0.5)  # limit 0.5
    assert flown[1].is_hover
    assert flown[2].is_hover and flown[3].is_hover
    assert flown[4] == flown[0]
    assert flown[5].is_hover and flown[6].is_hover and flown[7].is_hover
    assert flown[8] == Command(pitch=0.5)
