"""Faulty links laid out as a drone's ports, so that a client is simply pointed at the
relay instead of the drone: `open_ardrone_link` for an AR.Drone's port base,
`open_tello_link` for a Tello's three channels."""

from __future__ import annotations

import random

from sketchpilot.clock import Clock
from sketchpilot.drone.ardrone.config import ArdronePorts
from sketchpilot.drone.tello.commands import STATE_UDP_PORT, VIDEO_UDP_PORT
from sketchpilot.netfault.faults import LinkFaults
from sketchpilot.netfault.relay import Address, FaultyLink, UdpRelay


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


def steer_port_command(
    data: bytes, state_port: int, video_port: int
) -> tuple[bytes, tuple[int, int] | None]:
    """A Tello client's ``port S V`` (send my state to S, my video to V) rewritten to
    send them to `state_port` and `video_port` instead; returns the datagram to pass on
    and the client's (S, V), or the datagram unchanged and None for anything else (a
    bad ``port`` too: the drone answers ``error`` itself)."""
    try:
        words = data.decode("ascii").split()
    except UnicodeDecodeError:
        return data, None
    if len(words) != 3 or words[0] != "port" or not all(w.isdigit() for w in words[1:]):
        return data, None
    asked = (int(words[1]), int(words[2]))
    if not all(1 <= port <= 65535 for port in asked):
        return data, None
    return f"port {state_port} {video_port}".encode("ascii"), asked


class TelloLink(FaultyLink):
    """A Tello's three channels through relays; build it with `open_tello_link`.

    A Tello answers commands to whoever sent them, but sends its state and video to
    fixed ports of the client's host (8890 and 11111, or those of the SDK 2.0 ``port``
    command). So the drone is pointed at this link's `state_port` and `video_port`
    (the emulator's `state_port`/`video_port`), the client at `command_port`, and a
    client's own ``port`` command is rewritten on the way (`steer_port_command`): the
    streams follow it to the ports the client asked for, through the faults.
    """

    def __init__(
        self,
        faults: LinkFaults,
        *,
        clock: Clock,
        client: tuple[str, int, int],
        seed: int = 0,
    ) -> None:
        super().__init__(faults, clock=clock, seed=seed)
        host, state, video = client
        self._state = self.udp((host, state), towards_drone=False)
        self._video = self.udp((host, video), towards_drone=False)
        self._command: UdpRelay | None = None

    @property
    def state_port(self) -> int:
        """Where the drone must send its state."""
        return self._state.port

    @property
    def video_port(self) -> int:
        """Where the drone must send its video."""
        return self._video.port

    @property
    def command_port(self) -> int:
        """Where the client sends its commands (after `relay_commands`)."""
        if self._command is None:
            raise RuntimeError("relay_commands() first: the drone's address is not known")
        return self._command.port

    def relay_commands(self, drone: Address) -> int:
        """Relay commands to the drone's command port `drone`; returns `command_port`.

        Raises:
            OSError: no free port.
        """
        if self._command is None:
            self._command = self.udp(drone, rewrite=self._steer)
        else:
            self._command.retarget(drone)
        return self._command.port

    def _steer(self, data: bytes, client: Address) -> bytes:
        out, asked = steer_port_command(data, self.state_port, self.video_port)
        if asked is not None:
            self._state.retarget((client[0], asked[0]))
            self._video.retarget((client[0], asked[1]))
        return out


async def open_tello_link(
    faults: LinkFaults,
    *,
    clock: Clock,
    client_state_port: int = STATE_UDP_PORT,
    client_video_port: int = VIDEO_UDP_PORT,
    seed: int = 0,
    host: str = "127.0.0.1",
) -> TelloLink:
    """The state and video relays of a Tello link (see `TelloLink`), forwarding to the
    client's ports on `host` until its ``port`` command says others; then start the
    drone sending to the link's `state_port`/`video_port` and call `relay_commands`.

    Raises:
        OSError: no free port.
    """
    return TelloLink(
        faults, clock=clock, client=(host, client_state_port, client_video_port), seed=seed
    )
