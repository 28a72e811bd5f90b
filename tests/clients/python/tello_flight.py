"""One flight with djitellopy (PyPI 2.5.0), as its users write them; run as a process of
its own (djitellopy keeps module-level sockets and threads). Prints JSON lines.

    python tello_flight.py HOST COMMAND_PORT LOCAL_PORT STATE_PORT VIDEO_PORT MODE

MODE flight: connect, stream, take off, forward 50 cm, read height, battery and a
video frame with djitellopy's own parsers, land. MODE hover: connect, take off, then
hover until killed (a client that dies in flight).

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
    # The picture, once one has come through (on a lossy link it may take a keyframe).
    deadline = time.monotonic() + 15.0
    while reader.frame.std() <= 5 and time.monotonic() < deadline:
        time.sleep(0.1)
    frame = reader.frame
    say(
        "forward_done",
        height_cm=tello.get_height(),
        battery=tello.get_battery(),
        frame_shape=list(frame.shape),
        frame_std=float(frame.std()),
        pitch=tello.get_pitch(),
    )
    tello.land()
    say("landed", height_cm=tello.get_height())
    tello.streamoff()
    reader.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
