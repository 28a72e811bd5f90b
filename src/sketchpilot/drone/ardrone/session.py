"""The driver side of the AR.Drone protocol, sans-I/O.

`ArdroneSession` is fed navdata datagrams and the time, and says which datagrams to
send and when to wake it next; it never touches a socket or a clock. The transport
calls `poll(now_s)` at `next_deadline_s()` and whenever navdata arrives.

What it does (developer guide and SDK, see the protocol notes):

1. Wake the navdata stream (`01 00 00 00` to UDP 5554), again every `wake_period_s`
   while nothing arrives.
2. Clear a stale command ACK (AT*CTRL=5 until state bit 6 is 0), then send each
   configuration key: CONFIG_IDS + CONFIG, wait for the ACK bit, clear it with CTRL=5,
   next key. navdata_demo comes first (it ends bootstrap mode). Until the first ACK
   every datagram is numbered from 1 (a lost first datagram must not leave the drone
   ignoring a new session).
3. Flat trim (AT*FTRIM) on the ground, then `Connected` at the first demo navdata.
4. Throughout, every `command_period_s`: REF (take-off bit held while flying is wanted,
   emergency bit while an emergency toggle is pending) and PCMD (the latest command, or
   hover once it is `command_timeout_s` old), plus COMWDG while the drone reports its
   communication watchdog.
5. No navdata for `link_timeout_s`: `LinkDown`, and the session stops sending. The
   drone then hovers on its own and lands (its own 2 s watchdog).
"""

from __future__ import annotations

import enum
import struct

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState
from sketchpilot.drone.ardrone.at import (
    CTRL_ACK_CONTROL_MODE,
    AtCommand,
    AtSequencer,
    Calib,
    Comwdg,
    Config,
    ConfigIds,
    Ctrl,
    Ftrim,
    Ref,
)
from sketchpilot.drone.ardrone.config import ArdroneConfig
from sketchpilot.drone.ardrone.events import (
    BadNavdata,
    ConfigFailed,
    Connected,
    Event,
    LinkDown,
    NavdataReceived,
    Outgoing,
    StateChanged,
)
from sketchpilot.drone.ardrone.navdata import ArdroneState, Navdata, NavdataError, parse_navdata
from sketchpilot.drone.ardrone.signs import command_to_pcmd, drone_state
from sketchpilot.errors import CommandRejected

__all__ = [
    "NAVDATA_WAKE",
    "ArdroneSession",
    "BadNavdata",
    "ConfigFailed",
    "Connected",
    "Event",
    "LinkDown",
    "NavdataReceived",
    "Outgoing",
    "Phase",
    "StateChanged",
]

NAVDATA_WAKE = struct.pack("<I", 1)
# CTRL=5 is repeated this often while the ACK bit stays set (node-ar-drone: 50 ms).
_ACK_CLEAR_PERIOD_S = 0.05
# An emergency toggle not confirmed by navdata within this time is given up.
_EMERGENCY_TOGGLE_TIMEOUT_S = 1.0


class Phase(enum.Enum):
    WAKING = "waking"  # waiting for the first navdata
    CLEARING_ACK = "clearing_ack"  # a stale ACK bit must go before the first CONFIG
    CONFIGURING = "configuring"
    READY = "ready"
    LOST = "lost"
    CLOSED = "closed"


class _Emergency(enum.Enum):
    NONE = "none"
    CUT = "cut"  # toggle until the emergency bit is set
    CLEAR = "clear"  # toggle until it is clear


class ArdroneSession:
    """Driver-side protocol state machine. All times are seconds on the caller's clock."""

    def __init__(self, config: ArdroneConfig, now_s: float) -> None:
        self.config = config
        self._seq = AtSequencer()
        self._phase = Phase.WAKING
        self._started_s = now_s
        self._events: list[Event] = []
        self._last_navdata_s: float | None = None
        self._first_navdata_s = now_s
        self._last_wake_s: float | None = None
        self._next_command_s = now_s
        self._last_seq: int | None = None
        # The drone runs a command only if its number is above the last it ran, and 1
        # resets its count: if a new session's first datagram is lost, the rest may be
        # below the old session's count and ignored. So each datagram starts at 1
        # until the drone acknowledges a CONFIG of ours.
        self._heard = False
        self.navdata: Navdata | None = None
        self.state: DroneState | None = None
        # Handshake.
        self._items = list(config.config_items())
        self._item = 0
        self._awaiting_ack = False  # a CONFIG was sent, its ACK not yet seen
        self._clearing_ack = False  # an ACK was seen, CTRL=5 until it clears
        self._sent_s = 0.0
        self._retries = 0
        self._trim_pending = False
        self._awaiting_demo = False  # configured and trimmed; waiting for demo navdata
        # Flight.
        self._command = Command.hover()
        self._command_s = -float("inf")
        self._want_flying = False
        self._emergency = _Emergency.NONE
        self._emergency_s = 0.0
        self._extra: list[AtCommand] = []  # one-off commands for the next datagram
        self.bad_packets = 0
        self.dropped_out_of_order = 0

    # ---- inputs ------------------------------------------------------------------

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def ready(self) -> bool:
        return self._phase is Phase.READY

    def receive_navdata(self, data: bytes, now_s: float) -> None:
        """Feed one datagram from the navdata port."""
        if self._phase in (Phase.LOST, Phase.CLOSED):
            return
        try:
            nav = parse_navdata(data)
        except NavdataError as exc:
            self.bad_packets += 1
            self._events.append(BadNavdata(str(exc)))
            return
        # Drop reordered or repeated datagrams; the SDK resets its expectation when the
        # drone reports its watchdog (the drone restarts its counter then).
        watchdog = ArdroneState.COM_WATCHDOG in nav.state
        if self._last_seq is not None and nav.sequence <= self._last_seq and not watchdog:
            self.dropped_out_of_order += 1
            return
        self._last_seq = nav.sequence
        if self._last_navdata_s is None:
            self._first_navdata_s = now_s
        self._last_navdata_s = now_s
        self.navdata = nav
        self._events.append(NavdataReceived(nav, now_s))
        new_state = drone_state(nav.state, nav.demo)
        if new_state != self.state:
            self._adopt(self.state, new_state, nav.state)
            self._events.append(StateChanged(self.state, new_state, now_s))
            self.state = new_state
        self._on_state_bits(nav.state, now_s)

    def set_command(self, command: Command, now_s: float) -> None:
        """The command to fly until `command_timeout_s` passes without a new one."""
        self._command = command
        self._command_s = now_s

    def takeoff(self, now_s: float) -> None:
        """Hold the take-off bit from now on.

        Raises:
            CommandRejected: not connected, in emergency, or the battery is too low.
        """
        self._check_open()
        if not self.ready:
            raise CommandRejected("the AR.Drone is still connecting; take off once it is ready")
        bits = self.navdata.state if self.navdata is not None else ArdroneState(0)
        if ArdroneState.EMERGENCY in bits or self._emergency is not _Emergency.NONE:
            raise CommandRejected("the AR.Drone is in emergency: reset it before taking off")
        if ArdroneState.VBAT_LOW in bits:
            raise CommandRejected("the AR.Drone's battery is too low to take off")
        self._want_flying = True
        self._next_command_s = min(self._next_command_s, now_s)

    def land(self, now_s: float) -> None:
        """Clear the take-off bit: the drone lands."""
        self._check_open()
        self._want_flying = False
        self._command = Command.hover()
        self._next_command_s = min(self._next_command_s, now_s)

    def emergency(self, now_s: float) -> None:
        """Cut the motors now (emergency toggle until navdata shows the emergency bit)."""
        self._check_open()
        self._want_flying = False
        self._command = Command.hover()
        if self.navdata is None or ArdroneState.EMERGENCY not in self.navdata.state:
            self._emergency = _Emergency.CUT
            self._emergency_s = now_s
        self._next_command_s = min(self._next_command_s, now_s)

    def reset(self, now_s: float) -> None:
        """Leave the emergency state (toggle until the emergency bit clears)."""
        self._check_open()
        self._want_flying = False
        if self.navdata is not None and ArdroneState.EMERGENCY in self.navdata.state:
            self._emergency = _Emergency.CLEAR
            self._emergency_s = now_s
            self._next_command_s = min(self._next_command_s, now_s)

    def flat_trim(self, now_s: float) -> None:
        """Tell the drone it lies level (AT*FTRIM); on the ground only.

        Raises:
            CommandRejected: the drone is not landed, or the link is down.
        """
        self._check_open()
        if self.state is not None and self.state is not DroneState.LANDED:
            raise CommandRejected("flat trim is for a drone landed on level ground")
        self._extra.append(Ftrim())
        self._next_command_s = min(self._next_command_s, now_s)

    def calibrate_magnetometer(self, now_s: float) -> None:
        """Start the magnetometer calibration (AT*CALIB=..,0): the drone turns in place.

        Raises:
            CommandRejected: the drone is not flying, or the link is down.
        """
        self._check_open()
        if self.state is None or not self.state.airborne:
            raise CommandRejected("the magnetometer is calibrated in flight: take off first")
        self._extra.append(Calib(0))
        self._next_command_s = min(self._next_command_s, now_s)

    def close(self) -> None:
        """Stop: nothing more is sent."""
        self._phase = Phase.CLOSED

    def _check_open(self) -> None:
        if self._phase is Phase.LOST:
            raise CommandRejected("the link to the AR.Drone is lost")
        if self._phase is Phase.CLOSED:
            raise CommandRejected("the AR.Drone session is closed")

    # ---- outputs -----------------------------------------------------------------

    def events(self) -> list[Event]:
        """The events since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    def next_deadline_s(self) -> float:
        """When `poll` has something to do next (inf once lost or closed)."""
        if self._phase in (Phase.LOST, Phase.CLOSED):
            return float("inf")
        command_s = float("inf") if self._phase is Phase.WAKING else self._next_command_s
        return min(command_s, self._link_deadline_s(), self._wake_due_s())

    def poll(self, now_s: float) -> Outgoing:
        """Advance to `now_s`: check the link, and return what is due to be sent."""
        if self._phase in (Phase.LOST, Phase.CLOSED):
            return Outgoing()
        if now_s >= self._link_deadline_s():
            self._lose_link(now_s)
            return Outgoing()
        navdata: tuple[bytes, ...] = ()
        if now_s >= self._wake_due_s():
            self._last_wake_s = now_s
            self._last_seq = None  # the drone may restart its counter for a new client
            navdata = (NAVDATA_WAKE,)
        at: tuple[bytes, ...] = ()
        # Nothing on the AT port before the drone is heard: its state decides the first
        # REF (`_adopt`).
        if self._phase is not Phase.WAKING and now_s >= self._next_command_s:
            if not self._heard:
                self._seq.reset()
            at = tuple(self._seq.pack(self._commands(now_s)))
            period = self.config.command_period_s
            self._next_command_s = max(self._next_command_s + period, now_s + period / 2)
        return Outgoing(at=at, navdata=navdata)

    # ---- internals ---------------------------------------------------------------

    def _wake_due_s(self) -> float:
        # Wake while nothing has arrived, and again whenever navdata has been silent for
        # a wake period (the drone may have forgotten our address); the SDK waits 1 s,
        # node-ar-drone 100 ms.
        period = self.config.wake_period_s
        last_wake = self._last_wake_s if self._last_wake_s is not None else -float("inf")
        if self._last_navdata_s is None:
            return last_wake + period
        return max(self._last_navdata_s, last_wake) + period

    def _link_deadline_s(self) -> float:
        if self._last_navdata_s is None:
            return self._started_s + self.config.connect_timeout_s
        if self._phase is not Phase.READY:
            # The handshake as a whole must finish within its own timeout too.
            return min(
                self._last_navdata_s + self.config.link_timeout_s,
                self._first_navdata_s + self.config.handshake_timeout_s,
            )
        return self._last_navdata_s + self.config.link_timeout_s

    def _lose_link(self, now_s: float) -> None:
        ref = self._last_navdata_s if self._last_navdata_s is not None else self._started_s
        self._events.append(
            LinkDown(
                now_s - ref,
                during_connect=self._phase is not Phase.READY,
                navdata_seen=self._last_navdata_s is not None,
            )
        )
        self._phase = Phase.LOST

    def _adopt(self, old: DroneState | None, new: DroneState, bits: ArdroneState) -> None:
        # The take-off bit follows the drone as found, never a stale wish (peer.py: a
        # new session's first REF is a level). Nothing goes out before the first
        # navdata; a drone found flying is held flying, hovering, until land(); one that
        # lands on its own (watchdog, battery, emergency) loses the bit.
        if old is None:
            self._want_flying = ArdroneState.FLY in bits and new.airborne
        elif new in (DroneState.LANDED, DroneState.EMERGENCY, DroneState.CRASHED):
            self._want_flying = False

    def _on_state_bits(self, bits: ArdroneState, now_s: float) -> None:
        ack = ArdroneState.COMMAND in bits
        if self._phase is Phase.WAKING:
            self._phase = Phase.CLEARING_ACK
            self._clearing_ack = True
        if self._clearing_ack and not ack:
            self._clearing_ack = False
            if self._phase is Phase.CLEARING_ACK:
                self._phase = Phase.CONFIGURING
            else:
                self._item += 1
            self._retries = 0
            self._sent_s = -float("inf")
            if self._item >= len(self._items):
                self._trim_pending = True
        elif self._awaiting_ack and ack:
            self._heard = True
            self._awaiting_ack = False
            self._clearing_ack = True
            self._sent_s = -float("inf")
        # Emergency toggles end when navdata shows their effect.
        emergency = ArdroneState.EMERGENCY in bits
        if (self._emergency is _Emergency.CUT and emergency) or (
            self._emergency is _Emergency.CLEAR and not emergency
        ):
            self._emergency = _Emergency.NONE

    def _handshake(self, now_s: float) -> list[AtCommand]:
        if self._clearing_ack:
            if now_s - self._sent_s >= _ACK_CLEAR_PERIOD_S:
                self._sent_s = now_s
                return [Ctrl(CTRL_ACK_CONTROL_MODE)]
            return []
        if self._phase is not Phase.CONFIGURING:
            return []
        if self._trim_pending:
            self._trim_pending = False
            self._awaiting_demo = True
            landed = self.navdata is None or ArdroneState.FLY not in self.navdata.state
            return [Ftrim()] if landed else []
        if self._awaiting_demo:
            # Ready once the drone reports its state in demo navdata: until then there
            # is no telemetry to fly on (a drone that never sends it is not connected).
            if self.navdata is not None and self.navdata.demo is not None:
                self._awaiting_demo = False
                self._phase = Phase.READY
                self._events.append(Connected(now_s))
            return []
        key, value = self._items[self._item]
        if self._awaiting_ack:
            if now_s - self._sent_s < self.config.ack_timeout_s:
                return []
            if self._retries >= self.config.config_retries:
                self._events.append(ConfigFailed(key, value))
                self._awaiting_ack = False
                self._item += 1
                self._retries = 0
                if self._item >= len(self._items):
                    self._trim_pending = True
                return self._handshake(now_s)
            self._retries += 1
        self._awaiting_ack = True
        self._sent_s = now_s
        return [ConfigIds(), Config(key, value)]

    def _commands(self, now_s: float) -> list[AtCommand]:
        if self._emergency is not _Emergency.NONE and (
            now_s - self._emergency_s > _EMERGENCY_TOGGLE_TIMEOUT_S
        ):
            self._emergency = _Emergency.NONE
        ref = Ref(takeoff=self._want_flying, emergency=self._emergency is not _Emergency.NONE)
        fresh = now_s - self._command_s <= self.config.command_timeout_s
        flying = self.state is not None and self.state.airborne
        command = self._command if fresh and flying and self._want_flying else Command.hover()
        commands: list[AtCommand] = [ref, command_to_pcmd(command)]
        bits = self.navdata.state if self.navdata is not None else ArdroneState(0)
        if ArdroneState.COM_WATCHDOG in bits and ArdroneState.NAVDATA_BOOTSTRAP not in bits:
            commands.append(Comwdg())
        commands += self._handshake(now_s)
        commands += self._extra
        self._extra = []
        return commands
