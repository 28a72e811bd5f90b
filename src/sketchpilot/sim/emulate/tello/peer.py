"""`TelloPeer`: the drone's side of the Tello SDK's command channel, sans-I/O.

Fed each command datagram with the time, the simulated drone's phase and its newest
telemetry and ground truth, it returns what a Tello answers (``ok``, ``error``, a value,
``unknown command: X``; nothing for ``rc``) and what it asks the drone to do: take
off, land, cut the motors, fly a relative move, start or stop the video. A take-off, a
landing or a move answers once done: the host flies it and calls `finished`. It never
touches a socket, a clock or the simulator: the emulator (`emulator.py`) pumps it, and
the tests pair it with the driver's `TelloSession` on a fake clock.

The rules (Tello SDK 2.0 user guide): nothing but ``command`` is obeyed before
``command``; one long command at a time (another answers ``error``); ``emergency``
and ``stop`` are obeyed at once, even during one; after `auto_land_s` without a command,
and with none in progress, the drone lands by itself (SDK 3.0, "Safety Function").
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.tello.commands import RC_MAX, SPEED_MAX_CM_S, SPEED_MIN_CM_S
from sketchpilot.drone.tello.state import STANDARD_GRAVITY_M_S2, format_state
from sketchpilot.sim.emulate.tello.config import TelloEmulatorConfig
from sketchpilot.sim.emulate.tello.moves import MOVE_DIRECTIONS, TURNS, RelativeMove, parse_move
from sketchpilot.sim.emulate.tello.wire import parse_ints, state_from_telemetry
from sketchpilot.sim.truth import GroundTruth

_UNSUPPORTED = frozenset(
    {"flip", "go", "curve", "jump", "mon", "moff", "mdirection", "wifi", "ap", "setfps",
     "setbitrate", "setresolution", "downvision", "motoron", "motoroff", "throwfly",
     "reboot", "EXT"}
)  # fmt: skip
# Commands that take no arguments (emergency is obeyed whatever follows it).
_NO_ARGUMENTS = frozenset({"takeoff", "land", "stop", "streamon", "streamoff"})
# A Tello's serial number is 14 characters; this one says it is not real.
SERIAL = "0TQEMULATOR000"


class Ask(enum.Enum):
    """What the peer asks the simulated drone (the host) to do."""

    TAKEOFF = "takeoff"  # answer with `finished` once up (or refused)
    RESET_AND_TAKEOFF = "reset_and_takeoff"  # after an emergency or a crash
    LAND = "land"  # answer with `finished` once down
    MOVE = "move"  # fly `PeerOutput.move` by setting `rc`; `finished` once there
    EMERGENCY = "emergency"  # cut the motors (no answer awaited)
    AUTO_LAND = "auto_land"  # land by itself: nobody waits for an answer
    CANCEL = "cancel"  # end the long command in progress (a move, at stop)
    VIDEO_ON = "video_on"
    VIDEO_OFF = "video_off"


@dataclass(frozen=True, slots=True)
class PeerOutput:
    """reply: the text to send back now (None: none now). asks: for the host, in order.
    move: the move to fly, with Ask.MOVE. heard: the datagram held a command (its
    sender is the client from now on)."""

    reply: str | None = None
    asks: tuple[Ask, ...] = ()
    move: RelativeMove | None = None
    heard: bool = True


class TelloPeer:
    """One Tello's command channel (see the module docstring)."""

    def __init__(self, config: TelloEmulatorConfig, now_s: float) -> None:
        self.config = config
        self.sdk_mode = False
        self.rc = Command.hover()
        """The stick setpoint the host flies (from ``rc``, or a move's)."""
        self.speed_cm_s = 100.0
        self.state_port = config.state_port
        self.video_port = config.video_port
        self.motor_time_s = 0.0
        self.auto_landings = 0
        """How many times it landed by itself for lack of commands."""
        self._last_command_s = now_s
        self._last_tick_s = now_s
        self._long: Ask | None = None  # the long command in progress

    @property
    def busy(self) -> bool:
        """A take-off, landing or move is in progress (its answer is still to come)."""
        return self._long is not None

    # --- the command channel ---------------------------------------------------------

    def on_datagram(
        self,
        data: bytes,
        phase: DroneState,
        telemetry: Telemetry | None,
        truth: GroundTruth | None,
        now_s: float,
    ) -> PeerOutput:
        """Answer one datagram; a datagram that is not ASCII or empty is ignored."""
        try:
            text = data.decode("ascii").strip("\r\n\x00 ")
        except UnicodeDecodeError:
            return PeerOutput(heard=False)
        words = text.split()
        if not words:
            return PeerOutput(heard=False)
        self._last_command_s = now_s
        verb, args = words[0], words[1:]
        if verb == "command":
            self.sdk_mode = True
            return PeerOutput("ok")
        if not self.sdk_mode:
            return PeerOutput("error")
        if verb == "rc":
            self._on_rc(args)
            return PeerOutput()
        return self._on_command(verb, args, phase, telemetry, truth)

    def finished(self, ok: bool, now_s: float) -> str:
        """The long command in progress ended (`ok`: it got there): its answer. The
        auto-land clock counts from here, so a long take-off is not silence."""
        self._long = None
        self.rc = Command.hover()
        self._last_command_s = now_s
        return "ok" if ok else "error"

    def tick(self, phase: DroneState, now_s: float) -> PeerOutput:
        """The state period went by: count the motors' time, land if left alone."""
        if phase.airborne:
            self.motor_time_s += now_s - self._last_tick_s
        self._last_tick_s = now_s
        silent_s = now_s - self._last_command_s
        if phase.airborne and not self.busy and silent_s >= self.config.auto_land_s:
            self.auto_landings += 1
            self.rc = Command.hover()
            self._last_command_s = now_s
            return PeerOutput(asks=(Ask.AUTO_LAND,))
        return PeerOutput()

    def state_datagram(self, telemetry: Telemetry | None, truth: GroundTruth | None) -> bytes:
        """The state string a Tello sends (SDK 2.0 fields, or SDK 1.3's)."""
        state = state_from_telemetry(telemetry, truth, self.motor_time_s)
        return format_state(state, mission_pad_fields=self.config.sdk_version != "13")

    # --- inside ----------------------------------------------------------------------

    def _on_rc(self, args: list[str]) -> None:
        values = parse_ints(args, 4)
        if values is None or not all(-RC_MAX <= v <= RC_MAX for v in values):
            return  # a Tello ignores a bad rc
        a, b, c, d = (v / RC_MAX for v in values)
        # rc: a right, b forward, c up, d clockwise positive; Command is FLU.
        self.rc = Command(roll=-a, pitch=b, vz=c, yaw_rate=-d)

    def _on_command(
        self,
        verb: str,
        args: list[str],
        phase: DroneState,
        telemetry: Telemetry | None,
        truth: GroundTruth | None,
    ) -> PeerOutput:
        if verb == "emergency":
            cancel = (Ask.CANCEL,) if self._long is not None else ()
            self._long = None
            self.rc = Command.hover()
            return PeerOutput("ok", (*cancel, Ask.EMERGENCY))
        if args and verb in _NO_ARGUMENTS:
            return PeerOutput("error")
        if verb == "stop":
            # Hover now: a relative move ends here (a take-off or landing goes on).
            self.rc = Command.hover()
            if self._long is Ask.MOVE:
                self._long = None
                return PeerOutput("ok", (Ask.CANCEL,))
            return PeerOutput("ok")
        if verb.endswith("?"):
            return PeerOutput("error" if args else self._read(verb, telemetry, truth))
        if verb in ("streamon", "streamoff"):
            return PeerOutput("ok", (Ask.VIDEO_ON if verb == "streamon" else Ask.VIDEO_OFF,))
        if verb == "speed":
            values = parse_ints(args, 1)
            if values is None or not SPEED_MIN_CM_S <= values[0] <= SPEED_MAX_CM_S:
                return PeerOutput("error")
            self.speed_cm_s = float(values[0])
            return PeerOutput("ok")
        if verb == "port":
            values = parse_ints(args, 2)
            if values is None or not all(1 <= v <= 65535 for v in values):
                return PeerOutput("error")
            self.state_port, self.video_port = values
            return PeerOutput("ok")
        if verb in ("takeoff", "land", *MOVE_DIRECTIONS, *TURNS):
            return self._long_command(verb, args, phase, truth)
        if verb in _UNSUPPORTED:
            return PeerOutput("error Not supported")
        return PeerOutput(f"unknown command: {verb}")

    def _long_command(
        self, verb: str, args: list[str], phase: DroneState, truth: GroundTruth | None
    ) -> PeerOutput:
        if self._long is not None:
            return PeerOutput("error")
        if verb == "takeoff":
            if phase.airborne or phase is DroneState.LANDING:
                return PeerOutput("error")
            # After an emergency stop or a crash a Tello may take off again; the
            # simulator's reset puts the drone back on its start pad first.
            ask = Ask.TAKEOFF if phase is DroneState.LANDED else Ask.RESET_AND_TAKEOFF
            return self._start(ask)
        if not phase.airborne:
            return PeerOutput("error")
        if verb == "land":
            return self._start(Ask.LAND)
        request = parse_move(verb, args)
        if isinstance(request, str):
            return PeerOutput(request)
        if truth is None:
            return PeerOutput("error Not supported")
        move = RelativeMove(truth.pose, request, self.speed_cm_s / SPEED_MAX_CM_S)
        self._long = Ask.MOVE
        return PeerOutput(asks=(Ask.MOVE,), move=move)

    def _start(self, ask: Ask) -> PeerOutput:
        self._long = ask
        self.rc = Command.hover()
        return PeerOutput(asks=(ask,))

    def _read(self, verb: str, telemetry: Telemetry | None, truth: GroundTruth | None) -> str:
        state = state_from_telemetry(telemetry, truth, self.motor_time_s)
        g = STANDARD_GRAVITY_M_S2
        values = {
            "battery?": f"{round(state.battery_pct)}",
            "speed?": f"{self.speed_cm_s:.1f}",
            "time?": f"{round(self.motor_time_s)}s",
            "height?": f"{round(state.height_m * 10)}dm",
            "temp?": f"{round(state.templ_c)}~{round(state.temph_c)}C",
            "attitude?": (
                f"pitch:{round(math.degrees(state.pitch_rad))};"
                f"roll:{round(math.degrees(state.roll_rad))};"
                f"yaw:{round(math.degrees(state.yaw_rad))};"
            ),
            "baro?": f"{state.baro_m:.6f}",
            "acceleration?": (
                f"agx:{state.agx_m_s2 * 1000 / g:.2f};"
                f"agy:{state.agy_m_s2 * 1000 / g:.2f};"
                f"agz:{state.agz_m_s2 * 1000 / g:.2f};"
            ),
            "tof?": f"{round(state.tof_m * 1000)}mm",
            "wifi?": "90",
            "sdk?": self.config.sdk_version,
            "sn?": SERIAL,
            "active?": "ok",
        }
        return values.get(verb, f"unknown command: {verb}")
