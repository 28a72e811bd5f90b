"""One flight with djitellopy (PyPI 2.5.0), as its users write them; run as a process of
its own (djitellopy keeps module-level sockets and threads). Prints JSON lines.

    python tello_flight.py HOST COMMAND_PORT LOCAL_PORT STATE_PORT VIDEO_PORT MODE

MODE flight: connect, stream, take off, forward 50 cm, read height, battery and a
video frame with djitellopy's own parsers, land. MODE blind: the same without the
video. MODE hover: connect, take off, then hover until killed (a client that dies in
flight).

The drone's ports differ from the SDK's own on a test machine, so the class-level port
settings djitellopy documents are set before the first `Tello()`, and the command
address after it (djitellopy sends to the port it listens on; here they differ).
"""

from __future__ import annotations

import json
import sys
import time

from djitellopy import Tello


def say(event: str, **fields: object) -> None:
    print(json.dumps({"event": event, **fields}), flush=True)


def main() -> int:
    host, command_port, local_port, state_port, video_port, mode = sys.argv[1:7]
    Tello.CONTROL_UDP_PORT = int(local_port)
    Tello.STATE_UDP_PORT = int(state_port)
    Tello.VS_UDP_IP = host
    tello = Tello(host=host, vs_udp=int(video_port))
    tello.address = (host, int(command_port))
    say("started")
    tello.connect()
    say("connected", battery=tello.get_battery(), sdk=tello.query_sdk_version())
    if mode == "flight":
        tello.streamon()
        reader = tello.get_frame_read()
    tello.takeoff()
    say("airborne", height_cm=tello.get_height())
    if mode == "hover":
        while True:
            time.sleep(1.0)
    tello.move_forward(50)
    picture: dict[str, object] = {}
    if mode == "flight":
        # Give the first picture a moment on a loaded machine (well under the drone's
        # 15 s auto-land: nothing is sent meanwhile).
        deadline = time.monotonic() + 3.0
        while reader.frame.std() <= 5 and time.monotonic() < deadline:
            time.sleep(0.1)
        picture = {"frame_shape": list(reader.frame.shape), "frame_std": float(reader.frame.std())}
    say(
        "forward_done",
        height_cm=tello.get_height(),
        battery=tello.get_battery(),
        pitch=tello.get_pitch(),
        **picture,
    )
    tello.land()
    say("landed", height_cm=tello.get_height())
    if mode == "flight":
        tello.streamoff()
        reader.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
