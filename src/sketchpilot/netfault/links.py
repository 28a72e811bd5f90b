"""Faulty links laid out as a drone's ports, so that a client is simply pointed at the
relay instead of the drone."""

from __future__ import annotations

import random

from sketchpilot.clock import Clock
from sketchpilot.drone.ardrone.config import ArdronePorts
from sketchpilot.netfault.faults import LinkFaults
from sketchpilot.netfault.relay import FaultyLink


async def open_ardrone_link(
    drone: ArdronePorts,
    faults: LinkFaults,
    *,
    clock: Clock,
    seed: int = 0,
    host: str = "127.0.0.1",
) -> tuple[FaultyLink, ArdronePorts]:
    """Relays in front of an AR.Drone (or its emulator) at host:`drone`'s ports, on a
    free port base of their own (navdata +4 and AT +6 over UDP, video +5 and the
    configuration +9 over TCP). Returns the link and the ports to point a client at.

    Raises:
        OSError: no free port base was found.
    """
    pick = random.Random(seed)
    for attempt in range(50):
        base = ArdronePorts(pick.randrange(20000, 60000, 10))
        link = FaultyLink(faults, clock=clock, seed=seed)
        try:
            link.udp((host, drone.navdata), port=base.navdata)
            link.udp((host, drone.at), port=base.at)
            await link.tcp((host, drone.video), port=base.video)
            await link.tcp((host, drone.control), port=base.control)
        except OSError:
            await link.close()
            if attempt == 49:
                raise
            continue
        return link, base
    raise AssertionError("unreachable")
