"""The world as data: the default room, validation, and its MJCF."""

from __future__ import annotations

import math

import pytest

from sketchpilot.geometry import Pose
from sketchpilot.sim.world import Material, Part, Shape, World, WorldObject, default_world, to_mjcf


def test_the_default_room_has_the_papers_objects_with_labels() -> None:
    world = default_world()
    assert world.size_m == (8.0, 6.0, 3.0)
    assert {"fire_alarm", "ball", "cabinet"} <= set(world.names)
    assert len(world.names) >= 6  # a few pieces of furniture besides
    assert all(obj.label for obj in world.objects)
    assert world.object("ball").label == "sports ball"


def test_the_fire_alarm_is_on_a_wall_at_about_2_2_m() -> None:
    world = default_world()
    x, y, z = world.object("fire_alarm").center_m
    assert z == pytest.approx(2.2, abs=0.1)
    half_x, half_y = world.size_m[0] / 2, world.size_m[1] / 2
    assert min(half_x - abs(x), half_y - abs(y)) < 0.2


def test_the_ball_rests_on_the_cabinet_about_1_m_up() -> None:
    world = default_world()
    cabinet = world.object("cabinet").sample_points_m()
    top = cabinet[:, 2].max()
    assert top == pytest.approx(1.0, abs=0.1)
    bx, by, bz = world.object("ball").center_m
    radius = world.object("ball").parts[0].size_m[0]
    assert bz - radius == pytest.approx(top, abs=1e-6)
    assert cabinet[:, 0].min() < bx < cabinet[:, 0].max()
    assert cabinet[:, 1].min() < by < cabinet[:, 1].max()


def test_duplicate_or_reserved_object_names_are_rejected() -> None:
    part = Part(Shape.BOX, (0.1, 0.1, 0.1), (0.0, 0.0, 0.1), Material.WOOD)
    with pytest.raises(ValueError, match="unique"):
        World(objects=(WorldObject("a", "a", (part,)), WorldObject("a", "b", (part,))))
    with pytest.raises(ValueError, match="reserved"):
        World(objects=(WorldObject("drone", "drone", (part,)),))
    with pytest.raises(ValueError, match="names"):
        WorldObject("a ball", "ball", (part,))


def test_parts_with_the_wrong_number_of_sizes_are_rejected() -> None:
    with pytest.raises(ValueError, match="sphere part needs 1"):
        Part(Shape.SPHERE, (0.1, 0.2), (0.0, 0.0, 0.0), Material.BALL)
    with pytest.raises(ValueError, match="positive"):
        Part(Shape.BOX, (0.1, 0.0, 0.1), (0.0, 0.0, 0.0), Material.WOOD)


def test_poses_outside_the_room_or_not_finite_are_rejected() -> None:
    world = default_world()
    world.check_pose(Pose(0.0, 0.0, 1.0, math.pi))
    for bad in (Pose(4.5, 0, 1, 0), Pose(0, -3.5, 1, 0), Pose(0, 0, 5, 0), Pose(0, 0, -1, 0),
                Pose(math.nan, 0, 1, 0), Pose(0, 0, 1, math.inf)):  # fmt: skip
        with pytest.raises(ValueError):
            world.check_pose(bad)


def test_the_mjcf_loads_in_mujoco_with_a_geom_per_object_part() -> None:
    from sketchpilot.sim.gl import mujoco

    world = default_world()
    xml, assets = to_mjcf(
        world, drone_half_size_m=(0.2, 0.2, 0.05), drone_mass_kg=0.4, camera_fovy_deg=50.0,
        camera_pos_m=(0.25, 0.0, 0.0), width_px=320, height_px=180, timestep_s=0.005,
    )  # fmt: skip
    assert all(name.endswith(".png") and data[:4] == b"\x89PNG" for name, data in assets.items())
    model = mujoco.MjModel.from_xml_string(xml, assets)
    for obj in world.objects:
        for i in range(len(obj.parts)):
            assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{obj.name}/{i}") >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front") >= 0
    assert model.ntex >= 10  # textured surfaces, built in code


def test_every_material_has_a_textured_image() -> None:
    from sketchpilot.sim.textures import material_textures

    textures = material_textures()
    for material in Material:
        image, repeat = textures[material.value]
        assert image.dtype.name == "uint8" and image.ndim == 3 and image.shape[2] == 3
        assert image.std() > 3  # texture, not a flat colour
        assert min(repeat) > 0
    assert {"floor", "wall", "ceiling"} <= set(textures)
