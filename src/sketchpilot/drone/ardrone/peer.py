"""The drone's side of the AR.Drone protocol, sans-I/O (what the emulator speaks).

`ArdronePeer` is fed AT datagrams and the time and answers with navdata datagrams and
a `FlightIntent`: what the pilot on the other end asks the aircraft to do. It follows
the protocol as the developer guide and the SDK describe it, so that any AR.Drone
client can fly it, not only sketchpilot's driver:

- Sequence numbers: a command runs only if its number is greater than the last one
  accepted; number 1 resets the counter.
- AT*REF bit 8 rising = emergency toggle (cut the motors, or leave emergency).
- AT*REF bit 9, the start input: 1 = take off (held while flying), 0 = land. The guide
  says to repeat 1 until navdata shows flying, and 0 to land (notes A5); Parrot's SDK
  testing tool sets start = 1 at its initialisation and node-ar-drone holds it from
  its first REF once take-off is asked for, and a landed drone takes off for them. So
  the first REF of a client session (a command numbered 1 begins one) acts on its
  level: 1 takes off a landed drone, 0 lands a flying one. Within a session the bit
  acts on its edges: after the drone landed on its own (com watchdog, low battery) a
  client still holding 1 must release it and set it anew, or begin a new session.
  Whether a real drone re-takes off for a held bit after a watchdog landing is
  [UNVERIFIED] (closed firmware): the emulator takes the cautious side and the driver
  never relies on it (session.py drops the bit when the drone lands by itself). The
  drone reports its start input in navdata state bit 5 (USER_FEEDBACK_START), which
  Parrot's control engine reads to toggle take-off and landing.
- AT*PCMD / PCMD_MAG: flag bit 0 set = fly the four axes, clear = hover. A PCMD is
  held until the next one, or for `pcmd_hold_s` at most.
- AT*CONFIG (after CONFIG_IDS): stored, and answered with the ACK state bit (6) until
  AT*CTRL=5 clears it. `general:navdata_demo` TRUE ends bootstrap mode; the control
  maxima scale PCMD.
- Watchdogs: no command for 50 ms sets the COM_WATCHDOG bit (AT*COMWDG or any command
  clears it); for `link_timeout_s` (2 s, `general:com_watchdog`) sets COM_LOST and
  hovers; `land_after_s` later the drone lands on its own.
"""

from __future__ import annotations

import enum
import logging
import math
from dataclasses import dataclass, replace

from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.ardrone.at import (
    CTRL_ACK_CONTROL_MODE,
    CTRL_CFG_GET_CONTROL_MODE,
    AtError,
    Comwdg,
    Config,
    ConfigIds,
    Ctrl,
    Ftrim,
    Pcmd,
    PcmdMag,
    Ref,
    parse_command,
    split_commands,
)
from sketchpilot.drone.ardrone.navdata import (
    ArdroneState,
    encode_navdata,
)
from sketchpilot.drone.ardrone.signs import demo_from_telemetry, sim_option

_log = logging.getLogger(__name__)

# Bits a healthy, powered AR.Drone always reports (as in a real capture: altitude
# control, camera ready, PIC version OK, the four firmware threads).
_HEALTHY = (
    ArdroneState.ALTITUDE
    | ArdroneState.CAMERA
    | ArdroneState.PIC_VERSION
    | ArdroneState.ATCODEC_THREAD_ON
    | ArdroneState.NAVDATA_THREAD_ON
    | ArdroneState.VIDEO_THREAD_ON
    | ArdroneState.ACQ_THREAD_ON
)
# Full navdata carries every option (27 as the SDK's zimmu_3000); demo mode the demo
# and vision_detect options unless general:navdata_options asks for others.
_FULL_TAGS = tuple(range(28))
_DEMO_MASK = (1 << 0) | (1 << 16)
_COM_WATCHDOG_S = 0.05
_HOVERING_LOST_COM = 8  # minor state of HOVERING (control_states.h)
_LOW_BATTERY_PCT = 20.0
_SEQ_MAX = 2**32 - 1


class LinkState(enum.Enum):
    OK = "ok"
    WATCHDOG = "watchdog"  # no command for 50 ms: the bit is set, nothing else changes
    LOST = "lost"  # no command for link_timeout_s: hover
    LANDING = "landing"  # lost for land_after_s more: land


@dataclass(frozen=True, slots=True)
class Limits:
    """The configured maxima that scale PCMD (control:euler_angle_max, ...), SI units."""

    euler_angle_max_rad: float = 0.2094
    vz_max_m_s: float = 0.7
    yaw_rate_max_rad_s: float = 1.745
    altitude_max_m: float = 3.0


@dataclass(frozen=True, slots=True)
class FlightIntent:
    """What the client asks for, since the previous `poll`.

    takeoffs / landings / emergency_toggles: how many REF edges of each kind came in.
    pcmd: the progressive command to fly now, in the drone's signs (hover when stale,
    when the client asked to hover, or when the link is lost).
    link: the watchdog's view of the client. land_now: the watchdog's own landing
    is due (once).
    """

    takeoffs: int
    landings: int
    emergency_toggles: int
    pcmd: Pcmd
    link: LinkState
    land_now: bool
    flat_trims: int


class ArdronePeer:
    """Drone-side protocol state. Times are seconds on the caller's clock."""

    def __init__(
        self,
        now_s: float,
        *,
        link_timeout_s: float = 2.0,  # general:com_watchdog; a client may change it
        land_after_s: float = 2.0,
        pcmd_hold_s: float = 0.5,
    ) -> None:
        for name, value in (
            ("link_timeout_s", link_timeout_s),
            ("land_after_s", land_after_s),
            ("pcmd_hold_s", pcmd_hold_s),
        ):
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        self.link_timeout_s = link_timeout_s
        self.land_after_s = land_after_s
        self.pcmd_hold_s = pcmd_hold_s
        self.config: dict[str, str] = {
            "general:navdata_demo": "FALSE",
            "general:com_watchdog": "2",
            "control:euler_angle_max": "0.2094",
            "control:control_vz_max": "700",
            "control:control_yaw": "1.745",
            "control:outdoor": "FALSE",
            "control:flight_without_shell": "FALSE",
            "control:altitude_max": "3000",
            "video:video_codec": str(0x81),
            "video:video_channel": "0",
        }
        self.limits = Limits()
        self._last_seq = 0
        self._last_command_s: float | None = None
        self._started_s = now_s
        self._ack = False
        # Bit 9 as this session's client last sent it (None: its first REF is a level).
        self._takeoff_bit: bool | None = None
        self._emergency_bit = False
        self.sessions = 0  # client sessions begun (a command numbered 1 begins one)
        self._takeoffs = 0
        self._landings = 0
        self._toggles = 0
        self._trims = 0
        self._pcmd = Pcmd.hover()
        self._pcmd_s = -math.inf
        self._landed_by_watchdog = False
        self._navdata_seq = 0
        self._bootstrap = True
        self._config_requested = False
        self.accepted = 0
        self.ignored = 0
        self.malformed = 0

    @property
    def demo_mode(self) -> bool:
        return self.config["general:navdata_demo"].upper() == "TRUE"

    @property
    def bootstrap(self) -> bool:
        """True until a client sets general:navdata_demo (TRUE for demo navdata, FALSE
        for full navdata): until then only headers are sent."""
        return self._bootstrap

    def option_tags(self) -> tuple[int, ...]:
        """The options each navdata packet carries now (empty in bootstrap mode)."""
        if self._bootstrap:
            return ()
        if not self.demo_mode:
            return _FULL_TAGS
        try:
            mask = int(self.config.get("general:navdata_options", str(_DEMO_MASK)), 0)
        except ValueError:
            mask = _DEMO_MASK
        return tuple(tag for tag in _FULL_TAGS if mask & (1 << tag)) or (0,)

    # ---- AT commands --------------------------------------------------------------

    def receive_at(self, datagram: bytes, now_s: float) -> None:
        """Apply the commands of one AT datagram (malformed ones are ignored, as the
        drone does)."""
        try:
            lines = split_commands(datagram)
        except AtError as exc:
            self.malformed += 1
            _log.debug("AT datagram dropped: %s", exc)
            return
        for line in lines:
            try:
                sequenced = parse_command(line)
            except AtError as exc:
                self.malformed += 1
                _log.debug("AT command ignored: %s", exc)
                continue
            if sequenced.seq == 1:
                # A client numbers its first command 1 when it (re)connects (guide, SDK,
                # pyardrone; node-ar-drone's 0 comes first and is dropped): a new session.
                self._last_seq = 0
                self._takeoff_bit = None
                self.sessions += 1
            if sequenced.seq <= self._last_seq:
                self.ignored += 1
                continue
            self._last_seq = sequenced.seq
            self.accepted += 1
            self._last_command_s = now_s
            self._landed_by_watchdog = False
            self._apply(sequenced.command, now_s)

    def _apply(self, command: object, now_s: float) -> None:
        match command:
            case Ref():
                # Bit 9 as the real drone treats it: see the module docstring.
                if command.takeoff and self._takeoff_bit is not True:
                    self._takeoffs += 1
                elif not command.takeoff and self._takeoff_bit is not False:
                    self._landings += 1
                if command.emergency and not self._emergency_bit:
                    self._toggles += 1
                self._takeoff_bit = command.takeoff
                self._emergency_bit = command.emergency
            case Pcmd():
                self._pcmd, self._pcmd_s = command, now_s
            case PcmdMag():
                self._pcmd, self._pcmd_s = command.as_pcmd(), now_s
            case Config():
                self._set_config(command.key, command.value)
                if command.key == "general:navdata_demo":
                    self._bootstrap = False
                self._ack = True
            case Ctrl():
                if command.mode == CTRL_ACK_CONTROL_MODE:
                    self._ack = False
                elif command.mode == CTRL_CFG_GET_CONTROL_MODE:
                    self._config_requested = True
            case Ftrim():
                self._trims += 1
            case ConfigIds() | Comwdg():
                pass  # any accepted command already fed the watchdog
            case _:
                _log.debug("AT command not emulated: %r", command)

    def _set_config(self, key: str, value: str) -> None:
        self.config[key] = value
        try:
            if key == "control:euler_angle_max":
                self.limits = replace(self.limits, euler_angle_max_rad=_bounded(value, 0.0, 0.52))
            elif key == "control:control_vz_max":
                vz_m_s = _bounded(value, 0.0, 2000.0) / 1000.0
                self.limits = replace(self.limits, vz_max_m_s=vz_m_s)
            elif key == "control:control_yaw":
                self.limits = replace(self.limits, yaw_rate_max_rad_s=_bounded(value, 0.0, 6.11))
            elif key == "general:com_watchdog":
                self.link_timeout_s = _bounded(value, 0.0, 60.0)
            elif key == "control:altitude_max":
                altitude_m = _bounded(value, 0.0, 100000.0) / 1000.0
                self.limits = replace(self.limits, altitude_max_m=altitude_m)
        except ValueError:
            _log.info("ignored configuration %s=%r (out of range)", key, value)

    # ---- outputs ------------------------------------------------------------------

    def link_state(self, now_s: float) -> LinkState:
        last = self._last_command_s
        if last is None:
            # Nobody has connected yet: nothing to fail safe from, and no landing to
            # remember. The watchdog bit is set, as in a real drone's bootstrap packet
            # (protocol notes A8.1: bit 30 in a capture taken before any command).
            waited_s = now_s - self._started_s
            return LinkState.WATCHDOG if waited_s >= _COM_WATCHDOG_S else LinkState.OK
        silence = now_s - last
        if silence >= self.link_timeout_s + self.land_after_s:
            return LinkState.LANDING
        if silence >= self.link_timeout_s:
            return LinkState.LOST
        if silence >= _COM_WATCHDOG_S:
            return LinkState.WATCHDOG
        return LinkState.OK

    def pcmd(self, now_s: float) -> Pcmd:
        """The progressive command to fly now (hover when stale or the link is lost)."""
        stale = now_s - self._pcmd_s > self.pcmd_hold_s
        lost = self.link_state(now_s) in (LinkState.LOST, LinkState.LANDING)
        return Pcmd.hover() if stale or lost else self._pcmd

    def poll(self, now_s: float) -> FlightIntent:
        """The client's requests since the last poll, and the command to fly now."""
        link = self.link_state(now_s)
        land_now = False
        if link is LinkState.LANDING and not self._landed_by_watchdog:
            land_now = True  # a client back in this session still holding bit 9: no edge
            self._landed_by_watchdog = True
        intent = FlightIntent(
            takeoffs=self._takeoffs,
            landings=self._landings,
            emergency_toggles=self._toggles,
            pcmd=self.pcmd(now_s),
            link=link,
            land_now=land_now,
            flat_trims=self._trims,
        )
        self._takeoffs = self._landings = self._toggles = self._trims = 0
        return intent

    def state_bits(self, telemetry: Telemetry | None, now_s: float) -> ArdroneState:
        bits = _HEALTHY
        link = self.link_state(now_s)
        if self.demo_mode:
            bits |= ArdroneState.NAVDATA_DEMO
        if self._bootstrap:
            bits |= ArdroneState.NAVDATA_BOOTSTRAP
        if self._ack:
            bits |= ArdroneState.COMMAND
        if link is not LinkState.OK:
            bits |= ArdroneState.COM_WATCHDOG
        if link in (LinkState.LOST, LinkState.LANDING):
            bits |= ArdroneState.COM_LOST
        if self._takeoff_bit is True:
            bits |= ArdroneState.USER_FEEDBACK_START
        if telemetry is not None:
            if telemetry.state.airborne or telemetry.state is DroneState.LANDING:
                bits |= ArdroneState.FLY
            if telemetry.state in (DroneState.EMERGENCY, DroneState.CRASHED):
                bits |= ArdroneState.EMERGENCY
            if telemetry.battery_pct < _LOW_BATTERY_PCT:
                bits |= ArdroneState.VBAT_LOW
        return bits

    def navdata(self, telemetry: Telemetry | None, now_s: float, *, num_frames: int = 0) -> bytes:
        """The next navdata datagram: headers only in bootstrap mode; then demo +
        vision_detect (or the options general:navdata_options asks for) in demo mode,
        every option in full mode. Options the simulator has no data for are zeros."""
        self._navdata_seq = self._navdata_seq + 1 if self._navdata_seq < _SEQ_MAX else 1
        bits = self.state_bits(telemetry, now_s)
        tags = self.option_tags()
        if not tags or telemetry is None:
            return encode_navdata(bits, self._navdata_seq)
        demo = demo_from_telemetry(telemetry, num_frames=num_frames)
        if self.link_state(now_s) is LinkState.LOST and telemetry.state.airborne:
            demo = replace(demo, ctrl_minor=_HOVERING_LOST_COM)
        elapsed_s = max(0.0, now_s - self._started_s)
        options = [sim_option(tag, demo, telemetry, elapsed_s) for tag in tags if tag != 0]
        return encode_navdata(
            bits, self._navdata_seq, demo=demo if 0 in tags else None, options=options
        )

    def pop_config_request(self) -> bool:
        """True once after each accepted AT*CTRL=<s>,4,0 (send `config_text()` then)."""
        requested, self._config_requested = self._config_requested, False
        return requested

    def config_text(self) -> bytes:
        """The configuration as the drone sends it on the control port ("key = value")."""
        return "".join(f"{k} = {v}\n" for k, v in sorted(self.config.items())).encode("ascii")


def _bounded(text: str, low: float, high: float) -> float:
    value = float(text)
    if not math.isfinite(value) or not low < value <= high:
        raise ValueError(f"{value} outside ({low}, {high}]")
    return value
