"""PX4 and ArduPilot Copter vehicles over MAVLink 2 (pymavlink's message set).

`wire.py` (numbers and the datagram codec), `mapping.py` (Command <-> body velocity),
`rtp.py` (H.264 over RTP) are pure; `session.py` is the sans-I/O ground-station side;
`link.py`, `video.py` and `drone.py` bind them to sockets, PyAV and the clock.
"""

from sketchpilot.drone.mavlink.drone import DEFAULT_URL, MavlinkConfig, MavlinkDrone
from sketchpilot.drone.mavlink.mapping import VelocityLimits

__all__ = ["DEFAULT_URL", "MavlinkConfig", "MavlinkDrone", "VelocityLimits"]
