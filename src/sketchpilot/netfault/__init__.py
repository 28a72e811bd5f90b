"""A bad Wi-Fi link on loopback: relays that lose, delay, jitter, reorder, duplicate
and black out traffic between a drone client and a drone (or its emulator).

Used by the tests and the benchmarks; see `faults.py` (the sans-I/O model) and
`relay.py` (the UDP and TCP relays).
"""

from sketchpilot.netfault.faults import (
    CLEAN,
    Blackout,
    FaultCounts,
    FaultModel,
    FaultProfile,
    LinkFaults,
)
from sketchpilot.netfault.links import (
    TelloLink,
    open_ardrone_link,
    open_tello_link,
    steer_port_command,
)
from sketchpilot.netfault.relay import FaultyLink, TcpRelay, UdpRelay

__all__ = [
    "CLEAN",
    "Blackout",
    "FaultCounts",
    "FaultModel",
    "FaultProfile",
    "FaultyLink",
    "LinkFaults",
    "TcpRelay",
    "TelloLink",
    "UdpRelay",
    "open_ardrone_link",
    "open_tello_link",
    "steer_port_command",
]
