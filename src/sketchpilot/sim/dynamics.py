"""The AR.Drone-like command response and flight states, as a pure model.

`FlightModel` is what the AR.Drone's on-board controller does, reduced to first-order
responses: it takes the body's position and velocity (from the physics) and the latest
`Command`, and returns an `Actuation`: the attitude to hold and the world-frame force to
apply. The physics engine (MuJoCo, in `sketchpilot.sim.engine`) adds gravity, contacts and
collisions. No I/O, no clock: the caller passes `dt_s` and `now_s`.

The response, per axis (AR.Drone SDK 2.0 semantics, see `AirframeParams`):

- roll/pitch: a fraction of `max_tilt_deg`, reached with a first-order lag
  (`tilt_lag_s`); the tilt accelerates the drone by g * tan(tilt), and linear air drag
  (`drag_per_s`) caps the speed at `max_speed_m_s`.
- vz: a fraction of `max_vz_m_s`, followed with time constant `vz_lag_s`.
- yaw_rate: a fraction of `max_yaw_rate_deg_s`, with lag `yaw_lag_s`.
- A zero command (or none for `command_timeout_s`) hovers: the drone brakes, then holds
  the point where it stopped (the AR.Drone does this with its downward camera) and its
  altitude.
- Take-off climbs to `takeoff_height_m` above the ground and hovers; land descends at
  `landing_vz_m_s` and stops the motors on touch-down; the battery drains over
  `battery_life_s` of flight and an empty battery lands the drone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState
from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import wrap_angle_rad
from sketchpilot.sim.config import GRAVITY_M_S2, AirframeParams

# Speed below which a braking drone counts as stopped and starts holding its position.
_STOPPED_M_S = 0.08
_STOPPED_VZ_M_S = 0.05
# Take-off ends when the drone is this close to its hover height.
_TAKEOFF_DONE_M = 0.05
# Nearer than this to the floor (or a ceiling) the drone descends (or climbs) no faster
# than the landing speed.
_GROUND_SLOW_M = 0.4
# Touch-down: vertical speed above this while touching the ground counts as landed.
_TOUCHDOWN_VZ_M_S = -0.05


_HOVER = Command()


@dataclass(frozen=True, slots=True)
class Actuation:
    """What the model asks of the physics for one step.

    motors_on: False lets the body fall freely (landed, crashed, emergency).
    roll_rad, pitch_rad, yaw_rad: the attitude to hold (REP-103); yaw_rate_rad_s its
    rate. force_n: world-frame force on the body's centre, gravity compensation included.
    """

    motors_on: bool
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    yaw_rate_rad_s: float
    force_n: tuple[float, float, float]


def _lag(value: float, target: float, dt_s: float, tau_s: float) -> float:
    """One step of a first-order lag (exact for a constant target)."""
    return target + (value - target) * math.exp(-dt_s / tau_s)


class FlightModel:
    """The drone's flight controller: states, command response, hover hold, battery."""

    def __init__(self, airframe: AirframeParams) -> None:
        self._p = airframe
        self._max_tilt_rad = math.radians(airframe.max_tilt_deg)
        self._max_yaw_rate_rad_s = math.radians(airframe.max_yaw_rate_deg_s)
        self._drag_per_s = airframe.drag_per_s
        self.state = DroneState.LANDED
        self.battery_pct = 100.0
        self.roll_rad = 0.0
        self.pitch_rad = 0.0
        self.yaw_rad = 0.0
        self.yaw_rate_rad_s = 0.0
        self._vz_ref_m_s = 0.0
        self._command = _HOVER
        self._command_time_s = -math.inf
        self._hold_xy_m: tuple[float, float] | None = None
        self._hold_z_m: float | None = None
        self._takeoff_z_m = 0.0

    # ------------------------------------------------------------------ requests

    def reset(self, yaw_rad: float, *, airborne_z_m: float | None = None) -> None:
        """Back to rest at a new heading: landed, or hovering at `airborne_z_m`."""
        self.roll_rad = self.pitch_rad = self.yaw_rate_rad_s = self._vz_ref_m_s = 0.0
        self.yaw_rad = wrap_angle_rad(yaw_rad)
        self._command = _HOVER
        self._command_time_s = -math.inf
        self._hold_xy_m = None
        self._hold_z_m = airborne_z_m
        self.state = DroneState.LANDED if airborne_z_m is None else DroneState.HOVERING

    def command(self, command: Command, now_s: float) -> None:
        """The pilot's latest command; it expires `command_timeout_s` after `now_s`."""
        if not isinstance(command, Command):
            raise ValueError(f"expected a Command, got {type(command).__name__}")
        self._command = command
        self._command_time_s = now_s

    def takeoff(self, ground_z_m: float) -> None:
        """Climb to the hover height above `ground_z_m` (the body's resting height).

        Raises:
            CommandRejected: crashed, in emergency, or the battery is empty.
        """
        if self.state in (DroneState.CRASHED, DroneState.EMERGENCY):
            raise CommandRejected(f"cannot take off while {self.state.value}: reset first")
        if self.battery_pct <= 0:
            raise CommandRejected("cannot take off: the battery is empty")
        if self.state is not DroneState.LANDED:
            return
        self.state = DroneState.TAKING_OFF
        self._takeoff_z_m = ground_z_m + self._p.takeoff_height_m
        self._hold_xy_m = None
        self._hold_z_m = None

    def land(self) -> None:
        """Descend and stop the motors on touch-down (nothing to do when not flying)."""
        if self.state.airborne:
            self.state = DroneState.LANDING

    def emergency(self) -> None:
        """Motors off now; the drone falls."""
        if self.state is not DroneState.CRASHED:
            self.state = DroneState.EMERGENCY

    def crash(self) -> None:
        """A collision: motors off, the drone falls and stays crashed until reset."""
        self.state = DroneState.CRASHED

    @property
    def motors_on(self) -> bool:
        return self.state.airborne or self.state is DroneState.LANDING

    # ------------------------------------------------------------------ stepping

    def effective_command(self, now_s: float) -> Command:
        """The command in force: the latest one, or hover once it has expired."""
        if now_s - self._command_time_s > self._p.command_timeout_s:
            return _HOVER
        return self._command

    def step(
        self,
        pos_m: npt.NDArray[np.float64],
        vel_m_s: npt.NDArray[np.float64],
        *,
        touching_ground: bool,
        now_s: float,
        dt_s: float,
        altitude_m: float = math.inf,
        headroom_m: float = math.inf,
    ) -> Actuation:
        """Advance the controller by `dt_s` from the body's world position and velocity.

        touching_ground: the body rests on something below it (for touch-down).
        altitude_m: height above whatever is below (the AR.Drone's ultrasound): near
        the ground the descent is slowed to the landing speed, so that holding "down"
        never hits the floor hard enough to crash. headroom_m: free height above; near
        a ceiling the climb is slowed the same way.
        """
        p = self._p
        if self.motors_on:
            self.battery_pct = max(0.0, self.battery_pct - 100.0 * dt_s / p.battery_life_s)
            if self.battery_pct <= 0.0 and self.state.airborne:
                self.state = DroneState.LANDING
        if self.state is DroneState.LANDING and touching_ground and vel_m_s[2] > _TOUCHDOWN_VZ_M_S:
            self.state = DroneState.LANDED
        if not self.motors_on:
            self.yaw_rate_rad_s = 0.0
            self._vz_ref_m_s = 0.0
            return Actuation(
                False, self.roll_rad, self.pitch_rad, self.yaw_rad, 0.0, (0.0, 0.0, 0.0)
            )

        cmd = self.effective_command(now_s)
        if self.state in (DroneState.TAKING_OFF, DroneState.LANDING):
            cmd = _HOVER  # the AR.Drone ignores the sticks during both
        elif self.state.airborne:
            self.state = DroneState.HOVERING if cmd.is_hover else DroneState.FLYING

        roll_ref, pitch_ref = self._tilt_reference(cmd, pos_m, vel_m_s)
        # The limit is on the total tilt, so that a diagonal is no faster than straight
        # ahead and max_speed_m_s holds in every direction.
        tilt = math.hypot(roll_ref, pitch_ref)
        if tilt > self._max_tilt_rad:
            roll_ref, pitch_ref = (v * self._max_tilt_rad / tilt for v in (roll_ref, pitch_ref))
        self.roll_rad = _lag(self.roll_rad, roll_ref, dt_s, p.tilt_lag_s)
        self.pitch_rad = _lag(self.pitch_rad, pitch_ref, dt_s, p.tilt_lag_s)
        yaw_rate_ref = cmd.yaw_rate * self._max_yaw_rate_rad_s
        self.yaw_rate_rad_s = _lag(self.yaw_rate_rad_s, yaw_rate_ref, dt_s, p.yaw_lag_s)
        self.yaw_rad = wrap_angle_rad(self.yaw_rad + self.yaw_rate_rad_s * dt_s)

        vz_ref = self._vz_reference(cmd, float(pos_m[2]), float(vel_m_s[2]))
        if altitude_m < _GROUND_SLOW_M:
            vz_ref = max(vz_ref, -p.landing_vz_m_s)
        if headroom_m < _GROUND_SLOW_M:
            vz_ref = min(vz_ref, p.landing_vz_m_s)
        self._vz_ref_m_s = vz_ref
        az = (vz_ref - float(vel_m_s[2])) / p.vz_lag_s

        # Thrust direction of R = Rz(yaw) Ry(pitch) Rx(roll) applied to +z (body up).
        cr, sr = math.cos(self.roll_rad), math.sin(self.roll_rad)
        cp, sp = math.cos(self.pitch_rad), math.sin(self.pitch_rad)
        fwd_acc = GRAVITY_M_S2 * sp * cr / (cp * cr)
        left_acc = GRAVITY_M_S2 * -sr / (cp * cr)
        cy, sy = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        ax = cy * fwd_acc - sy * left_acc - self._drag_per_s * float(vel_m_s[0])
        ay = sy * fwd_acc + cy * left_acc - self._drag_per_s * float(vel_m_s[1])
        m = p.mass_kg
        force = (m * ax, m * ay, m * (az + GRAVITY_M_S2))
        return Actuation(
            True, self.roll_rad, self.pitch_rad, self.yaw_rad, self.yaw_rate_rad_s, force
        )

    def _tilt_reference(
        self, cmd: Command, pos_m: npt.NDArray[np.float64], vel_m_s: npt.NDArray[np.float64]
    ) -> tuple[float, float]:
        """(roll, pitch) to aim for: the sticks, or the hover loop when they are centred."""
        p = self._p
        if cmd.roll != 0.0 or cmd.pitch != 0.0:
            self._hold_xy_m = None
            # Positive roll command moves left, which is a negative (left-wing-down) roll.
            return -cmd.roll * self._max_tilt_rad, cmd.pitch * self._max_tilt_rad
        vx, vy = float(vel_m_s[0]), float(vel_m_s[1])
        if self._hold_xy_m is None and math.hypot(vx, vy) < _STOPPED_M_S:
            self._hold_xy_m = (float(pos_m[0]), float(pos_m[1]))
        ax, ay = -p.hold_kd_per_s * vx, -p.hold_kd_per_s * vy
        if self._hold_xy_m is not None:
            ax -= p.hold_kp_per_s2 * (float(pos_m[0]) - self._hold_xy_m[0])
            ay -= p.hold_kp_per_s2 * (float(pos_m[1]) - self._hold_xy_m[1])
        # The tilt must also overcome drag at the current speed.
        ax += self._drag_per_s * vx
        ay += self._drag_per_s * vy
        cy, sy = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        fwd, left = cy * ax + sy * ay, -sy * ax + cy * ay
        limit = self._max_tilt_rad
        pitch = max(-limit, min(limit, math.atan2(fwd, GRAVITY_M_S2)))
        roll = max(-limit, min(limit, math.atan2(-left, GRAVITY_M_S2)))
        return roll, pitch

    def _vz_reference(self, cmd: Command, z_m: float, vz_m_s: float) -> float:
        p = self._p
        if self.state is DroneState.TAKING_OFF:
            error = self._takeoff_z_m - z_m
            if abs(error) < _TAKEOFF_DONE_M:
                self.state = DroneState.HOVERING
                self._hold_z_m = self._takeoff_z_m
            return max(-p.takeoff_vz_m_s, min(p.takeoff_vz_m_s, p.altitude_kp_per_s * error))
        if self.state is DroneState.LANDING:
            self._hold_z_m = None
            return -p.landing_vz_m_s
        if cmd.vz != 0.0:
            self._hold_z_m = None
            return cmd.vz * p.max_vz_m_s
        if self._hold_z_m is None:
            if abs(vz_m_s) >= _STOPPED_VZ_M_S:
                return 0.0
            self._hold_z_m = z_m
        error = self._hold_z_m - z_m
        return max(-p.max_vz_m_s, min(p.max_vz_m_s, p.altitude_kp_per_s * error))
