"""`SimWorld`: the simulator in this process, stepped by its caller.

Physics (MuJoCo), the AR.Drone-like flight model and the front camera, with no child
process and no clock: time is simulated time in seconds since the world was built, and
moves only when the caller steps it. `SimDrone` runs one of these inside its child
process; benchmarks, emulators and tests that do not need the process boundary use it
directly.

API::

    world = SimWorld(SimConfig())          # landed on the start pad, time 0
    world.takeoff(); world.send(Command(pitch=0.3))
    frames = world.advance_to(2.0)         # physics to t = 2 s; returns the frames due
    for f in frames: f.frame_id, f.time_s, f.image, f.truth
    world.telemetry()                      # Telemetry now (time_s = simulated time)
    world.pose, world.state, world.time_s
    world.reset(pose=None)                 # back on the pad (or hovering at `pose`)
    world.place(pose)                      # move the drone there now (scripted paths)
    world.render()                         # render the current view now, as a frame
    world.close()                          # release the renderer

Frames are due every 1 / camera.fps seconds of simulated time; `advance_to` renders each
frame whose capture time falls in the span (or only the newest, with
`latest_frame_only=True`, as a paced simulator that fell behind does). Every rendered
frame carries its `GroundTruth` (same frame_id). With `SimConfig.render = False` no frame
is rendered and the camera is never opened.

Crashes: any new contact between the drone's hull and the world whose speed along the
contact normal exceeds `crash_impact_speed_m_s` crashes the drone: motors off, it falls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sketchpilot.command import Command
from sketchpilot.drone.api import CameraInfo, DroneState, Telemetry
from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import Pose
from sketchpilot.sim.camera import FrontCamera
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.dynamics import FlightModel
from sketchpilot.sim.gl import mujoco
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.sim.world import to_mjcf

# A pose this high above the floor starts the drone hovering rather than landed.
AIRBORNE_MIN_Z_M = 0.2
# A start pose whose hull penetrates something deeper than this is inside it.
_OVERLAP_M = 0.01
# Allowance for float rounding when deciding whether a step or frame is due.
_EPS_S = 1e-9


NEAR_PLANE_M = 0.01  # the camera sees anything farther than this


@dataclass(frozen=True, slots=True, eq=False)
class RenderedFrame:
    """One rendered frame: image (H, W, 3) uint8 BGR and its ground truth."""

    frame_id: int
    time_s: float
    image: npt.NDArray[np.uint8]
    truth: GroundTruth


def _quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> npt.NDArray[np.float64]:
    """MuJoCo (w, x, y, z) quaternion of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def _euler_from_quat(q: npt.NDArray[np.float64]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a MuJoCo (w, x, y, z) quaternion, ZYX convention."""
    w, x, y, z = (float(v) for v in q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class SimWorld:
    """Physics, flight model and camera in one process (see the module docstring)."""

    def __init__(self, config: SimConfig | None = None) -> None:
        self.config = config if config is not None else SimConfig()
        cfg = self.config
        cam = cfg.camera
        half = cfg.airframe.half_size_m
        xml, assets = to_mjcf(
            cfg.world,
            drone_half_size_m=half,
            drone_mass_kg=cfg.airframe.mass_kg,
            camera_fovy_deg=cam.info.vfov_deg,
            camera_pos_m=cfg.camera_info.mount_m,
            width_px=cam.width_px,
            height_px=cam.height_px,
            timestep_s=1.0 / cfg.physics_rate_hz,
        )
        self._model = mujoco.MjModel.from_xml_string(xml, assets)
        # MuJoCo's near plane is a fraction of the model's extent (the room's size), which
        # would clip the floor in front of a landed drone's camera and leave the bottom of
        # the image black: set it to an absolute 1 cm instead.
        self._model.vis.map.znear = NEAR_PLANE_M / max(float(self._model.stat.extent), 1e-6)
        self._data = mujoco.MjData(self._model)
        self._dt_s = 1.0 / cfg.physics_rate_hz
        self._body_id = int(mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_BODY, "drone"))
        self._hull_id = int(mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_GEOM, "drone/hull"))
        jnt = int(mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_JOINT, "drone"))
        self._qpos = int(self._model.jnt_qposadr[jnt])
        self._qvel = int(self._model.jnt_dofadr[jnt])
        self._half_z_m = half[2]
        self._flight = FlightModel(cfg.airframe)
        self._camera = (
            FrontCamera(self._model, cfg.world, cam, self._body_id) if cfg.render else None
        )
        self._rng = np.random.default_rng(cfg.seed)
        self._steps = 0
        self._frame_id = 0
        self._next_frame_index = 0
        self._contacts: set[int] = set()
        self._geomid = np.zeros(1, dtype=np.int32)
        mujoco.mj_forward(self._model, self._data)  # geom positions, for the rays
        self.reset(cfg.start_pose)

    # ------------------------------------------------------------------ properties

    @property
    def time_s(self) -> float:
        """Simulated time since the world was built."""
        return self._steps * self._dt_s

    @property
    def model(self) -> Any:
        """The MuJoCo model (for tools and tests that render or query it themselves)."""
        return self._model

    @property
    def data(self) -> Any:
        """The MuJoCo data of the current state (read it; do not step it yourself)."""
        return self._data

    @property
    def state(self) -> DroneState:
        return self._flight.state

    @property
    def camera_info(self) -> CameraInfo:
        return self.config.camera_info

    @property
    def pose(self) -> Pose:
        """The drone's body pose in the world frame (its centre, REP-103 attitude)."""
        q = self._data.qpos
        x, y, z = (float(v) for v in q[self._qpos : self._qpos + 3])
        roll, pitch, yaw = _euler_from_quat(q[self._qpos + 3 : self._qpos + 7])
        return Pose(x, y, z, yaw, roll, pitch)

    @property
    def velocity_m_s(self) -> tuple[float, float, float]:
        """World-frame linear velocity."""
        v = self._data.qvel[self._qvel : self._qvel + 3]
        return (float(v[0]), float(v[1]), float(v[2]))

    @property
    def battery_pct(self) -> float:
        return self._flight.battery_pct

    # ------------------------------------------------------------------ requests

    def send(self, command: Command) -> None:
        """Fly `command` from now on; it expires after `command_timeout_s` of sim time.

        Raises:
            ValueError: not a Command.
        """
        self._flight.command(command, self.time_s)

    def takeoff(self) -> None:
        """Raises CommandRejected when crashed, in emergency or with an empty battery."""
        self._flight.takeoff(float(self._data.qpos[self._qpos + 2]))

    def land(self) -> None:
        self._flight.land()

    def emergency(self) -> None:
        self._flight.emergency()

    def reset(self, pose: Pose | None = None) -> None:
        """Put the drone back: landed on the start pad, or at `pose`.

        A pose more than 0.2 m above the floor hovers there; a lower one lands the drone
        on whatever is under (x, y) (its z is not used).

        Raises:
            ValueError: the pose is not finite, outside the room, or inside an object.
        """
        if pose is None:
            pose = self.config.start_pose or self.config.world.pad_pose
        self.config.world.check_pose(pose)
        airborne = pose.z_m >= AIRBORNE_MIN_Z_M
        z = pose.z_m if airborne else self._surface_below_m(pose.x_m, pose.y_m) + self._half_z_m
        saved = (self._data.qpos.copy(), self._data.qvel.copy())
        self._set_body(pose.x_m, pose.y_m, z, 0.0, 0.0, pose.yaw_rad)
        overlap = self._overlapping_geom()
        if overlap is not None:
            self._data.qpos[:], self._data.qvel[:] = saved
            mujoco.mj_forward(self._model, self._data)
            raise ValueError(
                f"the drone would be inside {overlap!r} at x={pose.x_m:g}, y={pose.y_m:g}, "
                f"z={z:g} m: choose a free spot"
            )
        self._flight.reset(pose.yaw_rad, airborne_z_m=z if airborne else None)
        self._contacts = self._hull_contacts()

    def _surface_below_m(self, x_m: float, y_m: float) -> float:
        """Height of the first surface under (x, y), looking down from the ceiling."""
        top = np.array([x_m, y_m, self.config.world.size_m[2] - 0.01])
        dist = mujoco.mj_ray(
            self._model, self._data, top, np.array([0.0, 0.0, -1.0]), None, 1, self._body_id,
            self._geomid,
        )  # fmt: skip
        return 0.0 if dist < 0 else float(top[2] - dist)

    def _overlapping_geom(self) -> str | None:
        """The name of a geom the hull penetrates by more than 1 cm (for its object)."""
        d = self._data
        for i in range(d.ncon):
            c = d.contact[i]
            if self._hull_id in (c.geom1, c.geom2) and c.dist < -_OVERLAP_M:
                other = int(c.geom2 if c.geom1 == self._hull_id else c.geom1)
                name = mujoco.mj_id2name(self._model, mujoco.mjtObj.mjOBJ_GEOM, other) or "?"
                return str(name).split("/")[0]
        return None

    def place(self, pose: Pose) -> None:
        """Move the drone to `pose` now (for scripted camera paths).

        The attitude is taken from the pose; an airborne drone keeps its state and the
        hover loop holds the new position; the battery is kept.

        Raises:
            ValueError: the pose is not finite, outside the room, or inside an object.
        """
        self.config.world.check_pose(pose)
        state, battery = self._flight.state, self._flight.battery_pct
        self.reset(pose)
        if state.airborne:
            self._flight.state = state
        self._flight.battery_pct = battery
        self._flight.roll_rad, self._flight.pitch_rad = pose.roll_rad, pose.pitch_rad
        self._set_body(
            pose.x_m, pose.y_m, self._data.qpos[self._qpos + 2], pose.roll_rad, pose.pitch_rad,
            pose.yaw_rad,
        )  # fmt: skip

    def _set_body(
        self, x: float, y: float, z: float, roll: float, pitch: float, yaw: float
    ) -> None:
        q = self._data.qpos
        q[self._qpos : self._qpos + 3] = (x, y, z)
        q[self._qpos + 3 : self._qpos + 7] = _quat_from_euler(roll, pitch, yaw)
        self._data.qvel[self._qvel : self._qvel + 6] = 0.0
        self._data.xfrc_applied[self._body_id] = 0.0
        mujoco.mj_forward(self._model, self._data)

    # ------------------------------------------------------------------ stepping

    def step(self) -> None:
        """One physics step (1 / physics_rate_hz of simulated time)."""
        m, d = self._model, self._data
        pos = d.qpos[self._qpos : self._qpos + 3]
        vel = d.qvel[self._qvel : self._qvel + 3].copy()
        act = self._flight.step(
            pos,
            vel,
            touching_ground=self._touching_ground(),
            now_s=self.time_s,
            dt_s=self._dt_s,
            altitude_m=self.altitude_m if self._flight.motors_on else math.inf,
            headroom_m=self._headroom_m() if self._flight.motors_on else math.inf,
        )
        if act.motors_on:
            # The flight controller holds the attitude; physics moves the body.
            d.qpos[self._qpos + 3 : self._qpos + 7] = _quat_from_euler(
                act.roll_rad, act.pitch_rad, act.yaw_rad
            )
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, d.qpos[self._qpos + 3 : self._qpos + 7])
            # Free-joint angular velocity is in the body frame.
            d.qvel[self._qvel + 3 : self._qvel + 6] = rot.reshape(3, 3).T @ (
                0.0,
                0.0,
                act.yaw_rate_rad_s,
            )
            d.xfrc_applied[self._body_id, :3] = act.force_n
            d.xfrc_applied[self._body_id, 3:] = 0.0
        else:
            d.xfrc_applied[self._body_id] = 0.0
        mujoco.mj_step(m, d)
        self._steps += 1
        self._check_impacts(vel)

    def _hull_contacts(self) -> set[int]:
        d = self._data
        out = set()
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 == self._hull_id:
                out.add(int(c.geom2))
            elif c.geom2 == self._hull_id:
                out.add(int(c.geom1))
        return out

    def _check_impacts(self, vel_before: npt.NDArray[np.float64]) -> None:
        d = self._data
        now = set()
        limit = self.config.airframe.crash_impact_speed_m_s
        for i in range(d.ncon):
            c = d.contact[i]
            if self._hull_id not in (c.geom1, c.geom2):
                continue
            other = int(c.geom2 if c.geom1 == self._hull_id else c.geom1)
            now.add(other)
            if other in self._contacts:
                continue
            normal_speed = abs(float(np.dot(vel_before, c.frame[:3])))
            if normal_speed > limit and self._flight.motors_on:
                self._flight.crash()
        self._contacts = now

    def _touching_ground(self) -> bool:
        return bool(self._contacts) and self.altitude_m < 0.03

    def _headroom_m(self) -> float:
        """Free height above the hull's top."""
        pnt = np.array(self._data.qpos[self._qpos : self._qpos + 3], dtype=np.float64)
        dist = mujoco.mj_ray(
            self._model, self._data, pnt, np.array([0.0, 0.0, 1.0]), None, 1, self._body_id,
            self._geomid,
        )  # fmt: skip
        return math.inf if dist < 0 else max(0.0, float(dist) - self._half_z_m)

    @property
    def altitude_m(self) -> float:
        """Height of the hull's underside above whatever is below it (as an ultrasound
        altimeter sees it); 0 when resting."""
        pnt = np.array(self._data.qpos[self._qpos : self._qpos + 3], dtype=np.float64)
        dist = mujoco.mj_ray(
            self._model, self._data, pnt, np.array([0.0, 0.0, -1.0]), None, 1, self._body_id,
            self._geomid,
        )  # fmt: skip
        if dist < 0:
            return float(pnt[2] - self._half_z_m)
        return max(0.0, float(dist) - self._half_z_m)

    def advance_to(self, t_s: float, *, latest_frame_only: bool = False) -> list[RenderedFrame]:
        """Step physics up to simulated time `t_s`, rendering the frames due on the way.

        Raises:
            ValueError: `t_s` is not finite.
        """
        if not math.isfinite(t_s):
            raise ValueError(f"time must be finite, got {t_s!r}")
        frames: list[RenderedFrame] = []
        frame_dt = 1.0 / self.config.camera.fps
        while True:
            if self._camera is not None and (
                self.time_s + _EPS_S >= self._next_frame_index * frame_dt
            ):
                behind = int((self.time_s + _EPS_S) / frame_dt) + 1
                self._next_frame_index = max(self._next_frame_index + 1, behind)
                if not (latest_frame_only and self._next_frame_index * frame_dt <= t_s + _EPS_S):
                    # (when only the latest is wanted, skip one that another follows)
                    frames.append(self.render())
            if (self._steps + 1) * self._dt_s > t_s + _EPS_S:
                return frames
            self.step()

    def render(self) -> RenderedFrame:
        """Render the current view now, as the next frame.

        Raises:
            CommandRejected: the world was built with `render=False`.
        """
        if self._camera is None:
            raise CommandRejected("this simulator was built without a camera (render=False)")
        image = self._camera.render(self._data, self._rng)
        truth = self.truth(self._frame_id)
        frame = RenderedFrame(self._frame_id, self.time_s, image, truth)
        self._frame_id += 1
        return frame

    def truth(self, frame_id: int) -> GroundTruth:
        """Ground truth for the current state (pose, and every object's projection)."""
        pose = self.pose
        objects = (
            () if self._camera is None else self._camera.objects(self._model, self._data, pose)
        )
        return GroundTruth(frame_id, self.time_s, pose, objects)

    def telemetry(self) -> Telemetry:
        """A telemetry sample now (time_s = simulated time; body-frame FLU velocity)."""
        pose = self.pose
        vx, vy, vz = self.velocity_m_s
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        return Telemetry(
            time_s=self.time_s,
            state=self._flight.state,
            battery_pct=self._flight.battery_pct,
            altitude_m=self.altitude_m,
            roll_rad=pose.roll_rad,
            pitch_rad=pose.pitch_rad,
            yaw_rad=pose.yaw_rad,
            vx_m_s=c * vx + s * vy,
            vy_m_s=-s * vx + c * vy,
            vz_m_s=vz,
        )

    def close(self) -> None:
        """Release the renderer (safe to call twice)."""
        if self._camera is not None:
            self._camera.close()
