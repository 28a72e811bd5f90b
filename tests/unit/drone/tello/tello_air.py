"""The Tello session and the emulator's `TelloPeer` on simulated time, joined by a
link that may lose, delay and black out datagrams (the netfault model, sans-I/O), over
a fake drone that climbs and lands in `CLIMB_S`."""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field

import numpy as np

from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello.events import Event, PhaseChanged, SessionPhase
from sketchpilot.drone.tello.session import TelloSession
from sketchpilot.geometry import Pose
from sketchpilot.netfault import CLEAN, Blackout, FaultModel, FaultProfile
from sketchpilot.sim.emulate.tello.config import TelloEmulatorConfig
from sketchpilot.sim.emulate.tello.peer import Ask, PeerOutput, TelloPeer
from sketchpilot.sim.truth import GroundTruth

CLIMB_S = 2.0  # how long the fake drone takes to climb (or to land)
WIFI = FaultProfile(loss=0.2, delay_s=0.04, jitter_s=0.02)


@dataclass
class Air:
    """Session, link and peer; `phase` is the fake drone's real phase."""

    up: FaultProfile = CLEAN
    down: FaultProfile = CLEAN
    seed: int = 0
    session: TelloSession = field(default_factory=TelloSession)
    now_s: float = 0.0
    phase: DroneState = DroneState.LANDED
    events: list[Event] = field(default_factory=list)
    asks: list[Ask] = field(default_factory=list)
    doing: tuple[Ask, float] | None = None
    blackout: Blackout = field(default_factory=Blackout)
    drop_replies: bool = False

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        self.peer = TelloPeer(TelloEmulatorConfig(), 0.0)
        self.up_model = FaultModel(self.up, rng.spawn(1)[0], self.blackout)
        self.down_model = FaultModel(self.down, rng.spawn(1)[0], self.blackout)
        # (delivery time, order, towards the drone?, is state?, datagram)
        self._wire: list[tuple[float, int, bool, bool, bytes]] = []
        self._order = itertools.count()
        self._next_state_s = 0.0

    def _put(self, to_drone: bool, state: bool, data: bytes) -> None:
        if self.drop_replies and not (to_drone or state):
            return
        model = self.up_model if to_drone else self.down_model
        for at_s in model.plan(self.now_s):
            heapq.heappush(self._wire, (at_s, next(self._order), to_drone, state, data))

    def telemetry(self) -> Telemetry:
        climbing = self.phase in (DroneState.TAKING_OFF, DroneState.LANDING)
        altitude_m = 0.5 if climbing else 1.0 if self.phase.airborne else 0.0
        return Telemetry(self.now_s, self.phase, 87.0, altitude_m)

    def truth(self) -> GroundTruth:
        return GroundTruth(0, self.now_s, Pose(0.0, 0.0, self.telemetry().altitude_m, 0.0), ())

    def act(self, out: PeerOutput) -> None:
        for ask in out.asks:
            self.asks.append(ask)
            if ask in (Ask.TAKEOFF, Ask.RESET_AND_TAKEOFF):
                self.phase, self.doing = DroneState.TAKING_OFF, (ask, self.now_s + CLIMB_S)
            elif ask in (Ask.LAND, Ask.AUTO_LAND):
                self.phase, self.doing = DroneState.LANDING, (ask, self.now_s + CLIMB_S)
            elif ask is Ask.EMERGENCY:
                self.phase, self.doing = DroneState.EMERGENCY, None

    def step(self) -> None:
        for datagram in self.session.datagrams_to_send():
            self._put(True, False, datagram)
        while self._wire and self._wire[0][0] <= self.now_s + 1e-9:
            _, _, to_drone, state, data = heapq.heappop(self._wire)
            if to_drone:
                out = self.peer.on_datagram(
                    data, self.phase, self.telemetry(), self.truth(), self.now_s
                )
                self.act(out)
                if out.reply is not None:
                    self._put(False, False, out.reply.encode("ascii"))
            elif state:
                self.events += self.session.on_state(data, self.now_s)
            else:
                self.events += self.session.on_reply(data, self.now_s)
            for datagram in self.session.datagrams_to_send():
                self._put(True, False, datagram)

    def run(self, duration_s: float, tick_s: float = 0.01) -> None:
        end_s = self.now_s + duration_s
        while self.now_s < end_s - 1e-9:
            self.now_s = round(self.now_s + tick_s, 9)
            if self.doing is not None and self.now_s >= self.doing[1]:
                ask, _ = self.doing
                self.doing = None
                up = ask in (Ask.TAKEOFF, Ask.RESET_AND_TAKEOFF)
                self.phase = DroneState.HOVERING if up else DroneState.LANDED
                if ask is not Ask.AUTO_LAND:
                    self._put(False, False, self.peer.finished(True, self.now_s).encode())
            if self.peer.sdk_mode and self.now_s >= self._next_state_s:
                self._next_state_s = self.now_s + 0.1
                self.act(self.peer.tick(self.phase, self.now_s))
                self._put(False, True, self.peer.state_datagram(self.telemetry(), self.truth()))
            deadline = self.session.next_deadline_s()
            if deadline is not None and deadline <= self.now_s + 1e-9:
                self.events += self.session.on_timer(self.now_s)
            self.step()

    def until(self, condition: object, timeout_s: float) -> None:
        assert callable(condition)
        end_s = self.now_s + timeout_s
        while not condition():
            assert self.now_s < end_s, f"not within {timeout_s} s: {self.session.flight_phase}"
            self.run(0.01)

    def request(self, command: cmds.TelloCommand) -> int:
        request_id = self.session.request(command, self.now_s)
        self.step()
        return request_id

    def connect(self) -> None:
        self.session.connect(self.now_s)
        self.until(lambda: self.session.phase is SessionPhase.CONNECTED, 30)

    def changes(self) -> list[DroneState]:
        return [e.phase for e in self.events if isinstance(e, PhaseChanged)]
