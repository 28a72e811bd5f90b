"""The world as data: the room, its furniture and named objects, and its MJCF.

World frame (see `sketchpilot.geometry`): x east, y north, z up, metres; the room's floor
centre is the origin. `default_world()` is an indoor lab like the paper's: an 8 x 6 x 3 m
room with textured walls, floor and ceiling, a start pad, a red fire alarm on the east
wall at 2.2 m, a soccer ball on a cabinet about 1 m high, and a few pieces of furniture.

`to_mjcf(world, ...)` turns a `World` into an MJCF document and the in-memory assets it
references (procedural PNG textures built with numpy, and the ball's mesh), so nothing is
read from disk or downloaded. Every object part becomes a static geom named
`"<object>/<index>"` (the ball's textured mesh, drawn but not colliding, is
`"<object>/<index>/visual"`); the drone is the body `"drone"`, its collision hull the
geom `"drone/hull"`, with the camera `"front"`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import Pose
from sketchpilot.sim.textures import material_textures, png


class Shape(Enum):
    BOX = "box"
    SPHERE = "sphere"
    CYLINDER = "cylinder"


class Material(Enum):
    """The procedural materials a part can have (see `_textures`)."""

    WOOD = "wood"
    METAL = "metal"
    FABRIC = "fabric"
    RED_PLASTIC = "red_plastic"
    WHITE_PLASTIC = "white_plastic"
    BALL = "ball"
    LEAF = "leaf"
    POT = "pot"
    PAD = "pad"
    BOOKS = "books"
    DOOR = "door"


def _fibonacci_sphere(n: int) -> npt.NDArray[np.float64]:
    """n nearly evenly spread unit vectors, shape (n, 3)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    theta = math.pi * (1 + math.sqrt(5)) * i
    return np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=1)


@dataclass(frozen=True, slots=True)
class Part:
    """One solid piece of an object.

    size_m: box half-sizes (x, y, z); sphere (radius,); cylinder (radius, half-height).
    pos_m: centre in the world frame. yaw_rad: rotation about z (boxes, cylinders).
    """

    shape: Shape
    size_m: tuple[float, ...]
    pos_m: tuple[float, float, float]
    material: Material
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        want = {Shape.BOX: 3, Shape.SPHERE: 1, Shape.CYLINDER: 2}[self.shape]
        if len(self.size_m) != want:
            raise ValueError(f"a {self.shape.value} part needs {want} sizes, got {self.size_m}")
        if not all(math.isfinite(v) and v > 0 for v in self.size_m):
            raise ValueError(f"part sizes must be positive, got {self.size_m}")
        if len(self.pos_m) != 3 or not all(math.isfinite(v) for v in self.pos_m):
            raise ValueError(f"part position must be 3 finite values, got {self.pos_m}")

    def extent_m(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The part's axis-aligned bounding box in the world frame: (min (3,), max (3,))."""
        pos = np.array(self.pos_m)
        if self.shape is Shape.SPHERE:
            r = self.size_m[0]
            return pos - r, pos + r
        if self.shape is Shape.CYLINDER:  # upright: its axis is z
            half = np.array([self.size_m[0], self.size_m[0], self.size_m[1]])
            return pos - half, pos + half
        corners = self.sample_points_m()
        return corners.min(axis=0), corners.max(axis=0)

    def sample_points_m(self) -> npt.NDArray[np.float64]:
        """Points on the part's surface hull, world frame, shape (N, 3), for projection."""
        if self.shape is Shape.SPHERE:
            local = _fibonacci_sphere(96) * self.size_m[0]
        elif self.shape is Shape.BOX:
            signs = np.array(
                [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float
            )
            local = signs * np.array(self.size_m)
        else:
            radius, half_h = self.size_m
            angles = np.linspace(0, 2 * math.pi, 24, endpoint=False)
            ring = np.stack([np.cos(angles), np.sin(angles)], axis=1) * radius
            local = np.concatenate(
                [np.column_stack([ring, np.full(24, z)]) for z in (-half_h, half_h)]
            )
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        out: npt.NDArray[np.float64] = local @ rot.T + np.array(self.pos_m)
        return out


@dataclass(frozen=True, slots=True)
class WorldObject:
    """A named object of the world: `name` is its identifier, `label` its class name."""

    name: str
    label: str
    parts: tuple[Part, ...]

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("_", "").isalnum():
            raise ValueError(f"object names are letters, digits and _, got {self.name!r}")
        if not self.label:
            raise ValueError(f"object {self.name!r} needs a label")
        if not self.parts:
            raise ValueError(f"object {self.name!r} needs at least one part")

    @property
    def center_m(self) -> tuple[float, float, float]:
        """Centre of the object's axis-aligned bounding box, world frame."""
        lows, highs = zip(*(p.extent_m() for p in self.parts), strict=True)
        mid = (np.min(lows, axis=0) + np.max(highs, axis=0)) / 2
        return (float(mid[0]), float(mid[1]), float(mid[2]))

    def sample_points_m(self) -> npt.NDArray[np.float64]:
        return np.concatenate([p.sample_points_m() for p in self.parts])


@dataclass(frozen=True, slots=True)
class World:
    """A room (size in metres, floor centre at the origin), a start pad, and objects.

    pad_m: the start pad's centre on the floor (x, y); pad_yaw_rad: the heading the drone
    starts with. Objects are static.
    """

    size_m: tuple[float, float, float] = (8.0, 6.0, 3.0)
    pad_m: tuple[float, float] = (-2.0, 0.0)
    pad_yaw_rad: float = 0.0
    objects: tuple[WorldObject, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if len(self.size_m) != 3 or not all(math.isfinite(v) and v >= 2 for v in self.size_m):
            raise ValueError(f"room size must be 3 values of at least 2 m, got {self.size_m}")
        names = [o.name for o in self.objects]
        if len(set(names)) != len(names):
            raise ValueError(f"object names must be unique, got {names}")
        if "drone" in names:
            raise ValueError("'drone' is reserved for the quadcopter")
        hx, hy = self.size_m[0] / 2, self.size_m[1] / 2
        if not (abs(self.pad_m[0]) < hx - 0.5 and abs(self.pad_m[1]) < hy - 0.5):
            raise ValueError(f"the start pad {self.pad_m} must be at least 0.5 m from the walls")

    def object(self, name: str) -> WorldObject:
        """The object called `name`. Raises KeyError naming the objects there are."""
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise KeyError(f"no object named {name!r} (objects: {', '.join(self.names)})")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    @property
    def pad_pose(self) -> Pose:
        """The drone landed on the start pad."""
        return Pose(self.pad_m[0], self.pad_m[1], PAD_TOP_M, self.pad_yaw_rad)

    def check_pose(self, pose: Pose) -> None:
        """Raise ValueError unless `pose` is finite and inside the room."""
        values = (pose.x_m, pose.y_m, pose.z_m, pose.yaw_rad, pose.roll_rad, pose.pitch_rad)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ValueError(f"pose values must be finite numbers, got {pose}")
        hx, hy, h = self.size_m[0] / 2, self.size_m[1] / 2, self.size_m[2]
        margin = 0.3
        if not (abs(pose.x_m) <= hx - margin and abs(pose.y_m) <= hy - margin):
            raise ValueError(
                f"pose x, y = ({pose.x_m:g}, {pose.y_m:g}) m is outside the room "
                f"(|x| <= {hx - margin:g}, |y| <= {hy - margin:g})"
            )
        if not 0.0 <= pose.z_m <= h - margin:
            raise ValueError(f"pose z = {pose.z_m:g} m must be in [0, {h - margin:g}]")
        if abs(pose.roll_rad) > 0.5 or abs(pose.pitch_rad) > 0.5:
            raise ValueError("pose roll and pitch must be within 0.5 rad of level")


PAD_TOP_M = 0.01


def _box(
    pos: tuple[float, float, float],
    half: tuple[float, float, float],
    mat: Material,
    yaw: float = 0.0,
) -> Part:
    return Part(Shape.BOX, half, pos, mat, yaw)


def _table(
    x: float, y: float, yaw: float, top_z: float, half_xy: tuple[float, float], mat: Material
) -> tuple[Part, ...]:
    """A top and four legs."""
    hx, hy = half_xy
    c, s = math.cos(yaw), math.sin(yaw)
    parts = [_box((x, y, top_z - 0.02), (hx, hy, 0.02), mat, yaw)]
    for lx, ly in ((hx - 0.05, hy - 0.05), (-hx + 0.05, hy - 0.05)):
        for sign in (1, -1):
            dx, dy = lx * sign, ly * sign
            leg_z = (top_z - 0.04) / 2
            parts.append(
                _box(
                    (x + c * dx - s * dy, y + s * dx + c * dy, leg_z),
                    (0.025, 0.025, leg_z),
                    Material.METAL,
                )
            )
    return tuple(parts)


def default_world() -> World:
    """The paper-like lab (8 x 6 x 3 m): see the module docstring."""
    ball_r = 0.11
    cabinet_top = 1.0
    objects = (
        WorldObject(
            "fire_alarm",
            "fire alarm",
            (
                _box((3.94, -1.2, 2.2), (0.06, 0.09, 0.12), Material.RED_PLASTIC),
                _box((3.875, -1.2, 2.26), (0.006, 0.05, 0.035), Material.WHITE_PLASTIC),
            ),
        ),
        WorldObject(
            "cabinet",
            "cabinet",
            (_box((2.5, 0.6, cabinet_top / 2), (0.3, 0.45, 0.5), Material.WOOD),),
        ),
        WorldObject(
            "ball",
            "sports ball",
            (Part(Shape.SPHERE, (ball_r,), (2.5, 0.6, cabinet_top + ball_r), Material.BALL),),
        ),
        WorldObject(
            "table", "dining table", _table(0.3, -2.0, 0.0, 0.75, (0.8, 0.45), Material.WOOD)
        ),
        WorldObject(
            "chair",
            "chair",
            (
                _box((0.3, -1.3, 0.45), (0.22, 0.22, 0.03), Material.FABRIC),
                _box((0.3, -1.1, 0.75), (0.22, 0.03, 0.28), Material.FABRIC),
                _box((0.3, -1.3, 0.21), (0.18, 0.18, 0.21), Material.METAL),
            ),
        ),
        WorldObject(
            "bookshelf",
            "bookshelf",
            (
                _box((-1.0, 2.78, 0.9), (0.6, 0.2, 0.9), Material.WOOD),
                _box((-1.0, 2.57, 0.9), (0.55, 0.015, 0.8), Material.BOOKS),
            ),
        ),
        WorldObject(
            "plant",
            "potted plant",
            (
                Part(Shape.CYLINDER, (0.16, 0.2), (3.4, 2.4, 0.2), Material.POT),
                Part(Shape.SPHERE, (0.35,), (3.4, 2.4, 0.75), Material.LEAF),
            ),
        ),
        WorldObject("door", "door", (_box((-3.98, -1.5, 1.0), (0.02, 0.45, 1.0), Material.DOOR),)),
        WorldObject(
            "sofa",
            "couch",
            (
                _box((-2.8, -2.5, 0.25), (0.9, 0.4, 0.25), Material.FABRIC),
                _box((-2.8, -2.82, 0.6), (0.9, 0.1, 0.35), Material.FABRIC),
            ),
        ),
    )
    return World(objects=objects)


def _uv_sphere_mesh(rings: int = 16, segments: int = 32) -> tuple[str, str, str]:
    """A unit UV sphere: (vertex, texcoord, face) MJCF attribute strings.

    The seam column is duplicated so texture coordinates wrap cleanly.
    """
    verts, uvs = [], []
    for r in range(rings + 1):
        lat = math.pi / 2 - r * math.pi / rings
        for s in range(segments + 1):
            lon = s * 2 * math.pi / segments
            verts.append(
                (math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat))
            )
            uvs.append((s / segments, r / rings))
    faces = []
    row = segments + 1
    for r in range(rings):
        for s in range(segments):
            a, b = r * row + s, r * row + s + 1
            c, d = a + row, b + row
            if r != 0:
                faces.append((a, c, b))
            if r != rings - 1:
                faces.append((b, c, d))
    fmt = " ".join
    return (
        fmt(f"{x:.5f} {y:.5f} {z:.5f}" for x, y, z in verts),
        fmt(f"{u:.5f} {v:.5f}" for u, v in uvs),
        fmt(f"{a} {b} {c}" for a, b, c in faces),
    )


def _xyz(values: tuple[float, ...]) -> str:
    return " ".join(f"{v:.4f}" for v in values)


def to_mjcf(
    world: World,
    *,
    drone_half_size_m: tuple[float, float, float],
    drone_mass_kg: float,
    camera_fovy_deg: float,
    camera_pos_m: tuple[float, float, float],
    width_px: int,
    height_px: int,
    timestep_s: float,
) -> tuple[str, dict[str, bytes]]:
    """The MJCF document for `world` with a drone, and its assets (file name -> bytes)."""
    textures = material_textures()
    assets = {f"{name}.png": png(img) for name, (img, _) in textures.items()}
    asset_xml = []
    for name, (_, (rx, ry)) in textures.items():
        asset_xml.append(f'<texture name="{name}" type="2d" file="{name}.png"/>')
        asset_xml.append(
            f'<material name="{name}" texture="{name}" texrepeat="{rx:g} {ry:g}" '
            f'specular="0.1" shininess="0.1" reflectance="0"/>'
        )
    verts, uvs, faces = _uv_sphere_mesh()

    lx, ly, lz = world.size_m
    hx, hy = lx / 2, ly / 2
    t = 0.05  # wall half-thickness
    walls = {
        "ceiling": ((0.0, 0.0, lz + t), (hx, hy, t), "ceiling"),
        "wall_e": ((hx + t, 0.0, lz / 2), (t, hy, lz / 2), "wall"),
        "wall_w": ((-hx - t, 0.0, lz / 2), (t, hy, lz / 2), "wall"),
        "wall_n": ((0.0, hy + t, lz / 2), (hx, t, lz / 2), "wall"),
        "wall_s": ((0.0, -hy - t, lz / 2), (hx, t, lz / 2), "wall"),
        "pad": ((world.pad_m[0], world.pad_m[1], PAD_TOP_M / 2), (0.4, 0.4, PAD_TOP_M / 2), "pad"),
    }
    room = [f'<geom name="floor" type="plane" size="{hx} {hy} 0.1" material="floor"/>']
    for name, (pos_m, half_m, material) in walls.items():
        room.append(
            f'<geom name="{name}" type="box" pos="{_xyz(pos_m)}" size="{_xyz(half_m)}" '
            f'material="{material}"/>'
        )
    for obj in world.objects:
        for i, part in enumerate(obj.parts):
            pos = _xyz(part.pos_m)
            euler = f'euler="0 0 {part.yaw_rad:.6f}"'  # radians: see <compiler>
            name = f'name="{obj.name}/{i}"'
            mat = part.material.value
            if part.shape is Shape.SPHERE and part.material is Material.BALL:
                # Visual: a UV-mapped mesh carries the panel texture; a sphere collides.
                r = part.size_m[0]
                mesh = f"{obj.name}_{i}_mesh"
                asset_xml.append(
                    f'<mesh name="{mesh}" scale="{r} {r} {r}" vertex="{verts}" '
                    f'texcoord="{uvs}" face="{faces}"/>'
                )
                room.append(
                    f'<geom {name} type="sphere" pos="{pos}" size="{r}" rgba="1 1 1 1" group="3"/>'
                )
                room.append(
                    f'<geom name="{obj.name}/{i}/visual" type="mesh" mesh="{mesh}" pos="{pos}" '
                    f'material="{mat}" '
                    'contype="0" conaffinity="0" mass="0" group="1"/>'
                )
                continue
            size = _xyz(part.size_m)
            room.append(
                f'<geom {name} type="{part.shape.value}" pos="{pos}" {euler} size="{size}" '
                f'material="{mat}"/>'
            )
    dx, dy, dz = drone_half_size_m
    cx, cy, cz = camera_pos_m
    # A flat hull box collides; rotor discs and the body are only drawn.
    drone = f"""
    <body name="drone" pos="{world.pad_m[0]} {world.pad_m[1]} {PAD_TOP_M + dz}">
      <freejoint name="drone"/>
      <geom name="drone/hull" type="box" size="{dx} {dy} {dz}" mass="{drone_mass_kg}"
            rgba="0.2 0.2 0.22 1" group="3"/>
      <geom type="box" size="{dx * 0.35} {dy * 0.25} {dz * 0.8}" material="drone"
            contype="0" conaffinity="0" mass="0"/>
      <geom type="cylinder" pos="{dx * 0.6} {dy * 0.6} {dz * 0.6}" size="{dx * 0.35} 0.005"
            rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0" mass="0"/>
      <geom type="cylinder" pos="{dx * 0.6} {-dy * 0.6} {dz * 0.6}" size="{dx * 0.35} 0.005"
            rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0" mass="0"/>
      <geom type="cylinder" pos="{-dx * 0.6} {dy * 0.6} {dz * 0.6}" size="{dx * 0.35} 0.005"
            rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0" mass="0"/>
      <geom type="cylinder" pos="{-dx * 0.6} {-dy * 0.6} {dz * 0.6}" size="{dx * 0.35} 0.005"
            rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0" mass="0"/>
      <camera name="front" pos="{cx} {cy} {cz}" xyaxes="0 -1 0 0 0 1" fovy="{camera_fovy_deg:.4f}"/>
    </body>"""
    xml = f"""<mujoco model="sketchpilot-room">
  <compiler angle="radian"/>
  <option timestep="{timestep_s:.6f}" gravity="0 0 -9.81"/>
  <visual>
    <global offwidth="{width_px}" offheight="{height_px}"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
    <map znear="0.02" zfar="30"/>
  </visual>
  <asset>
    {chr(10).join(asset_xml)}
  </asset>
  <worldbody>
    <light pos="0 0 {lz - 0.1}" dir="0 0 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <light pos="{hx / 2} {hy / 2} {lz - 0.1}" dir="-0.3 -0.3 -1" diffuse="0.25 0.25 0.25"
           castshadow="false"/>
    {chr(10).join(room)}
    {drone}
  </worldbody>
</mujoco>
"""
    return xml, assets
