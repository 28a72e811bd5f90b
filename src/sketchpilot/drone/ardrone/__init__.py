"""The Parrot AR.Drone 2.0 driver, over the drone's own protocol.

Use::

    drone = await open_ardrone("192.168.1.1", clock=clock)   # connected, landed
    # or, to connect later (what `sketchpilot serve` does with every drone):
    drone = ArdroneDrone("192.168.1.1", clock=clock, ports=ArdronePorts(5550))
    await drone.connect()

`port_base` / `ArdronePorts(N)` shift the ports to N+4 (navdata), N+5 (video), N+6
(AT commands), as `sketchpilot emulate ardrone --port-base N` serves them; the real
drone uses 5550. `ArdroneConfig` holds the flight limits sent to the drone (tilt,
vertical speed, yaw rate, altitude, indoor/outdoor) and the timing.

Modules, one concern each: `at`, `navdata`, `navdata_options`, `pave` (pure wire
formats), `signs` (the one sign mapping between `Command`/`Telemetry` and the wire),
`video` (H.264 with PyAV), `config` (limits and timing), `session` (the driver's
sans-I/O protocol state), `peer` (the drone's, for the emulator), `transport`
(asyncio sockets), `drone` (the `Drone` implementation).
"""

from sketchpilot.drone.ardrone.config import ArdroneConfig, ArdronePorts
from sketchpilot.drone.ardrone.drone import ArdroneDrone, open_ardrone

__all__ = ["ArdroneConfig", "ArdroneDrone", "ArdronePorts", "open_ardrone"]
