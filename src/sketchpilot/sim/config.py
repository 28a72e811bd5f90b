"""`SimConfig`: everything the simulator can be told, as one frozen dataclass tree.

The airframe and camera defaults are data, in `sim/params/ardrone2.toml` and
`sim/params/camera.toml`; `AirframeParams.load(path)` and `CameraParams.load(path)` read
other files of the same shape. Every field is validated on construction, so a bad value
fails with a ValueError that names it, before any process starts.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

from sketchpilot.checks import check_positive
from sketchpilot.drone.api import CameraInfo
from sketchpilot.geometry import Pose
from sketchpilot.sim.world import World, default_world

GRAVITY_M_S2 = 9.81


def _check_positive(obj: object, *names: str) -> None:
    for name in names:
        check_positive(f"{type(obj).__name__}.{name}", getattr(obj, name))


def _read_toml(cls: type[Any], path: Path | None, default_name: str) -> dict[str, Any]:
    if path is None:
        text = resources.files("sketchpilot.sim").joinpath("params", default_name).read_text()
    else:
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise ValueError(f"cannot read {cls.__name__} file {path}: {exc}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path or default_name} is not valid TOML: {exc}") from exc
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} keys in {path or default_name}: {unknown}")
    missing = sorted(known - set(data))
    if missing:
        raise ValueError(f"missing {cls.__name__} keys in {path or default_name}: {missing}")
    return data


@dataclass(frozen=True, slots=True)
class AirframeParams:
    """How the simulated quadcopter responds (AR.Drone 2.0 defaults, see ardrone2.toml).

    max_tilt_deg, max_vz_m_s, max_yaw_rate_deg_s: what a command of 1.0 asks for (the
    tilt limit applies to the total tilt: a full diagonal tilts no further).
    max_speed_m_s: horizontal speed at full tilt, where air drag balances thrust.
    *_lag_s: first-order time constants of tilt, vertical speed and yaw rate.
    hold_*: the hover loop that holds position when the command is zero.
    battery_life_s: flight time from full to empty. crash_impact_speed_m_s: a contact
    faster than this (along the contact normal) is a crash.
    command_timeout_s: a command not refreshed for this long expires and the drone hovers.
    """

    mass_kg: float
    half_size_m: tuple[float, float, float]
    max_tilt_deg: float
    max_vz_m_s: float
    max_yaw_rate_deg_s: float
    max_speed_m_s: float
    tilt_lag_s: float
    vz_lag_s: float
    yaw_lag_s: float
    takeoff_height_m: float
    takeoff_vz_m_s: float
    landing_vz_m_s: float
    hold_kp_per_s2: float
    hold_kd_per_s: float
    altitude_kp_per_s: float
    battery_life_s: float
    crash_impact_speed_m_s: float
    command_timeout_s: float

    def __post_init__(self) -> None:
        sizes = tuple(self.half_size_m)
        if len(sizes) != 3:
            raise ValueError(f"AirframeParams.half_size_m must have 3 values, got {sizes!r}")
        for value in sizes:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
                raise ValueError(f"AirframeParams.half_size_m must be positive, got {sizes!r}")
        object.__setattr__(self, "half_size_m", tuple(float(v) for v in sizes))
        _check_positive(self, *(f.name for f in fields(self) if f.name != "half_size_m"))
        if self.max_tilt_deg >= 45:
            raise ValueError(f"AirframeParams.max_tilt_deg must be < 45, got {self.max_tilt_deg}")
        if self.landing_vz_m_s >= self.crash_impact_speed_m_s:
            raise ValueError(
                "AirframeParams.landing_vz_m_s must be below crash_impact_speed_m_s, "
                f"got {self.landing_vz_m_s} >= {self.crash_impact_speed_m_s}"
            )

    @property
    def drag_per_s(self) -> float:
        """Linear drag coefficient (per unit mass) that caps speed at max_speed_m_s."""
        return GRAVITY_M_S2 * math.tan(math.radians(self.max_tilt_deg)) / self.max_speed_m_s

    @classmethod
    def load(cls, path: Path | None = None) -> AirframeParams:
        """Read a TOML airframe file (None: the bundled AR.Drone 2.0).

        Raises:
            ValueError: unreadable file, unknown or missing keys, or a bad value.
        """
        data = _read_toml(cls, path, "ardrone2.toml")
        data["half_size_m"] = tuple(data["half_size_m"])
        return cls(**data)


@dataclass(frozen=True, slots=True)
class CameraParams:
    """The front camera: image size, frame rate, horizontal field of view, mount offset.

    image_noise_std: Gaussian sensor noise in 8-bit grey levels (0 = none).
    """

    width_px: int
    height_px: int
    fps: float
    hfov_deg: float
    forward_offset_m: float
    up_offset_m: float
    image_noise_std: float

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"CameraParams.{name} must be an integer, got {value!r}")
            if not 16 <= value <= 4096:
                raise ValueError(f"CameraParams.{name} must be in [16, 4096], got {value}")
        _check_positive(self, "fps", "hfov_deg")
        if not 10 <= self.hfov_deg <= 150:
            raise ValueError(f"CameraParams.hfov_deg must be in [10, 150], got {self.hfov_deg}")
        if self.fps > 240:
            raise ValueError(f"CameraParams.fps must be at most 240, got {self.fps}")
        for name in ("forward_offset_m", "up_offset_m", "image_noise_std"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"CameraParams.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"CameraParams.{name} must be finite, got {value!r}")
        if self.image_noise_std < 0:
            raise ValueError(
                f"CameraParams.image_noise_std must be >= 0, got {self.image_noise_std}"
            )

    @property
    def info(self) -> CameraInfo:
        """The camera as the Drone interface describes it (size, field of view, rate)."""
        return CameraInfo(self.width_px, self.height_px, self.hfov_deg, self.fps)

    @classmethod
    def load(cls, path: Path | None = None) -> CameraParams:
        """Read a TOML camera file (None: the bundled front camera).

        Raises:
            ValueError: unreadable file, unknown or missing keys, or a bad value.
        """
        return cls(**_read_toml(cls, path, "camera.toml"))


@dataclass(frozen=True, slots=True)
class SimConfig:
    """The simulator's configuration.

    physics_rate_hz: physics steps per simulated second (>= 200).
    telemetry_rate_hz: telemetry samples per simulated second.
    start_pose: where `reset()` puts the drone; None means landed on the world's start
    pad. A pose more than 0.2 m above the floor starts the drone hovering there.
    seed: for the sensor noise.
    render: False skips the camera entirely (physics-only runs, faster).
    start_timeout_s: how long connecting may take before the simulator counts as lost.
    """

    airframe: AirframeParams = field(default_factory=AirframeParams.load)
    camera: CameraParams = field(default_factory=CameraParams.load)
    world: World = field(default_factory=default_world)
    physics_rate_hz: float = 200.0
    telemetry_rate_hz: float = 50.0
    start_pose: Pose | None = None
    seed: int = 0
    render: bool = True
    start_timeout_s: float = 30.0

    @property
    def camera_info(self) -> CameraInfo:
        """The camera as the Drone interface describes it, with its mount: at the front
        of the hull (half its length forward of the centre) plus the configured offsets."""
        cam = self.camera
        mount_m = (self.airframe.half_size_m[0] + cam.forward_offset_m, 0.0, cam.up_offset_m)
        return CameraInfo(cam.width_px, cam.height_px, cam.hfov_deg, cam.fps, mount_m)

    def __post_init__(self) -> None:
        if not isinstance(self.airframe, AirframeParams):
            raise ValueError(f"SimConfig.airframe must be AirframeParams, got {self.airframe!r}")
        if not isinstance(self.camera, CameraParams):
            raise ValueError(f"SimConfig.camera must be CameraParams, got {self.camera!r}")
        if not isinstance(self.world, World):
            raise ValueError(f"SimConfig.world must be a World, got {type(self.world).__name__}")
        _check_positive(self, "physics_rate_hz", "telemetry_rate_hz", "start_timeout_s")
        if not 200 <= self.physics_rate_hz <= 10000:
            raise ValueError(
                f"SimConfig.physics_rate_hz must be in [200, 10000], got {self.physics_rate_hz}"
            )
        if self.telemetry_rate_hz > self.physics_rate_hz:
            raise ValueError("SimConfig.telemetry_rate_hz must not exceed physics_rate_hz")
        if self.camera.fps > self.physics_rate_hz:
            raise ValueError("SimConfig camera fps must not exceed physics_rate_hz")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"SimConfig.seed must be a non-negative integer, got {self.seed!r}")
        if self.start_pose is not None:
            self.world.check_pose(self.start_pose)
