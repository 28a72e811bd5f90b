"""The DJI/Ryze Tello, driven over its SDK's text protocol (UDP 8889, 8890, 11111).

Connect with `open_tello`, which returns a connected `Drone`::

    from sketchpilot.clock import WallClock
    from sketchpilot.drone.tello import open_tello

    drone = await open_tello("192.168.10.1", clock=WallClock())
    await drone.takeoff()
    drone.send(Command(pitch=0.3))   # sent as `rc 0 30 0 0`

`open_tello(host="192.168.10.1", *, command_port=8889, state_port=8890,
video_port=11111, local_host="0.0.0.0", clock, config=None)`: the drone's address and
command port, and the local ports its state and video arrive on (0 picks free ones and
tells the drone with the SDK 2.0 ``port`` command). `TelloConfig` sets the stick range
(`max_rc_pct`), the video, and the command channel's timing (`TelloSessionConfig`).
`TelloDrone(TelloAddress(...), clock=...)` is the same drone not yet connected (what
`sketchpilot serve --drone tello` builds; it calls `connect()` itself).

Beyond the `Drone` interface: `TelloDrone.request(command)` sends any SDK command with
a reply and returns it (``battery?``, ``sdk?``...), `phase` is the flight phase as the
driver knows it, and `last_error` the last failure of a take-off or landing.

The modules, one concern each: `commands` (command strings and replies), `state` (the
state string), `session` (the command channel's rules, sans I/O), `video` (datagrams to
decoded images), `transport` (the asyncio sockets), `drone` (the `Drone` interface).
"""

from __future__ import annotations

from sketchpilot.drone.tello.drone import TelloDrone, open_tello
from sketchpilot.drone.tello.mapping import TelloConfig
from sketchpilot.drone.tello.timing import TelloSessionConfig

__all__ = ["TelloConfig", "TelloDrone", "TelloSessionConfig", "open_tello"]
