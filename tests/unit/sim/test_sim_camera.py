"""Rendering and ground truth, in process (SimWorld)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.engine import SimWorld
from sketchpilot.sim.gl import mujoco
from sketchpilot.sim.world import Material, Part, Shape, World, WorldObject


def facing(world: SimWorld, name: str, x: float, y: float, z: float) -> Pose:
    ox, oy, _ = world.config.world.object(name).center_m
    return Pose(x, y, z, math.atan2(oy - y, ox - x))


@pytest.fixture(scope="module")
def sim() -> SimWorld:
    world = SimWorld(SimConfig())
    yield world  # type: ignore[misc]
    world.close()


def test_a_frame_is_640x360_bgr_uint8_and_not_uniform(sim: SimWorld) -> None:
    sim.place(facing(sim, "ball", -2.0, 0.0, 1.07))
    frame = sim.render()
    assert frame.image.shape == (360, 640, 3)
    assert frame.image.dtype == np.uint8
    assert frame.image.flags["C_CONTIGUOUS"]
    assert frame.image.std() > 10
    assert frame.truth.frame_id == frame.frame_id


def test_a_landed_drone_sees_the_floor_down_to_the_bottom_of_the_image(sim: SimWorld) -> None:
    # The near plane must not clip the floor just in front of a camera a few cm up.
    sim.place(facing(sim, "ball", -2.0, 0.0, 0.07))
    bottom_rows = sim.render().image[-40:].astype(np.int32)
    assert bottom_rows.sum(axis=2).min() > 30


def test_the_ball_box_is_where_the_balls_pixels_are(sim: SimWorld) -> None:
    sim.place(facing(sim, "ball", 1.3, 0.3, 1.2))
    frame = sim.render()
    ball = frame.truth.object("ball")
    assert ball.visible and ball.box_px is not None
    # MuJoCo's segmentation render says which geom drew each pixel.
    pixels = seen_box(sim, "ball/0/visual")
    assert ball.box_px.iou(pixels) > 0.85
    # And the picture itself: the panels inside differ from the wall around the box.
    b = ball.box_px
    x0, y0, x1, y1 = int(b.x), int(b.y), int(b.x_max), int(b.y_max)
    inside = frame.image[y0:y1, x0:x1].reshape(-1, 3).astype(float)
    above = frame.image[y0 - 8 : y0 - 2, x0:x1].reshape(-1, 3)
    right = frame.image[y0:y1, x1 + 2 : x1 + 8].reshape(-1, 3)
    ring = np.concatenate([above, right]).astype(float)
    assert inside.std(axis=0).mean() > 1.5 * ring.std(axis=0).mean()


def test_an_object_behind_the_camera_is_not_visible(sim: SimWorld) -> None:
    pose = facing(sim, "ball", -2.0, 0.0, 1.07)
    sim.place(dataclasses.replace(pose, yaw_rad=pose.yaw_rad + math.pi))
    ball = sim.render().truth.object("ball")
    assert not ball.visible
    assert ball.box_px is None
    assert ball.distance_m > 3


def test_ground_truth_reports_pose_distance_and_bearing(sim: SimWorld) -> None:
    pose = facing(sim, "fire_alarm", 0.0, -1.2, 2.0)
    sim.place(pose)
    truth = sim.render().truth
    alarm = truth.object("fire_alarm")
    assert alarm.visible
    assert truth.pose.x_m == pytest.approx(0.0, abs=1e-6)
    assert truth.pose.yaw_rad == pytest.approx(pose.yaw_rad, abs=1e-6)
    assert alarm.bearing_rad == pytest.approx(pose.yaw_rad, abs=1e-6)
    # The camera sits at the front of the hull, ahead of the body's centre.
    ahead = sim.config.airframe.half_size_m[0] + sim.config.camera.forward_offset_m
    assert alarm.distance_m == pytest.approx(3.94 - 0.06 - ahead, abs=0.1)
    assert alarm.box_px is not None
    assert abs(alarm.box_px.cx - 320) < 15  # dead ahead: near the image centre column


def test_an_object_hidden_behind_another_is_not_visible() -> None:
    ball = WorldObject(
        "ball", "ball", (Part(Shape.SPHERE, (0.15,), (2.0, 0.0, 1.0), Material.BALL),)
    )

    def screen(y: float) -> WorldObject:
        return WorldObject(
            "screen", "screen", (Part(Shape.BOX, (0.05, 0.5, 0.5), (1.0, y, 1.0), Material.WOOD),)
        )

    for screen_y, expect_visible in ((0.0, False), (1.5, True)):
        world = World(objects=(ball, screen(screen_y)))
        sim = SimWorld(SimConfig(world=world, start_pose=Pose(-1.0, 0.0, 1.0, 0.0)))
        truth = sim.render().truth
        sim.close()
        assert truth.object("ball").visible is expect_visible
        assert truth.object("screen").visible  # in view either way


def test_sensor_noise_is_off_by_default_and_seeded_when_on() -> None:
    def two_frames(noise: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        cam = dataclasses.replace(SimConfig().camera, image_noise_std=noise, width_px=160,
                                  height_px=90)  # fmt: skip
        sim = SimWorld(SimConfig(camera=cam, seed=seed, start_pose=Pose(0.0, 0.0, 1.0, 0.0)))
        a, b = sim.render().image, sim.render().image
        sim.close()
        return a, b

    a, b = two_frames(0.0, 0)
    assert np.array_equal(a, b)
    a, b = two_frames(4.0, 7)
    assert not np.array_equal(a, b)
    assert 1.0 < np.abs(a.astype(int) - b.astype(int)).mean() < 10
    a2, _ = two_frames(4.0, 7)
    assert np.array_equal(a, a2)


def test_rendering_a_world_built_without_a_camera_is_rejected() -> None:
    sim = SimWorld(SimConfig(render=False))
    with pytest.raises(CommandRejected, match="render=False"):
        sim.render()
    assert sim.advance_to(1.0) == []
    assert sim.time_s == pytest.approx(1.0)


def test_advance_renders_every_frame_due_in_the_span_at_the_camera_rate() -> None:
    cam = dataclasses.replace(SimConfig().camera, width_px=64, height_px=36)
    sim = SimWorld(SimConfig(camera=cam))
    frames = sim.advance_to(1.0)
    assert [f.frame_id for f in frames] == list(range(31))  # t = 0, 1/30, ..., 30/30
    for k, frame in enumerate(frames):
        # Captured at the first physics step at or after k / 30 s.
        assert k / 30 - 1e-9 <= frame.time_s < k / 30 + 1 / sim.config.physics_rate_hz
        assert frame.truth.time_s == frame.time_s
    late = sim.advance_to(2.0, latest_frame_only=True)
    assert len(late) == 1 and late[0].time_s == pytest.approx(2.0)
    assert sim.advance_to(1.5) == []  # the past: nothing to do
    sim.close()


def test_the_fire_alarms_box_holds_red_pixels(sim: SimWorld) -> None:
    sim.place(facing(sim, "fire_alarm", 1.5, -1.2, 2.1))
    frame = sim.render()
    alarm = frame.truth.object("fire_alarm")
    assert alarm.visible and alarm.box_px is not None
    b = alarm.box_px
    patch = frame.image[int(b.y) : int(b.y_max), int(b.x) : int(b.x_max)].astype(float)
    blue, green, red = patch[..., 0].mean(), patch[..., 1].mean(), patch[..., 2].mean()
    assert red > 1.8 * green and red > 1.8 * blue


def seen_box(sim: SimWorld, geom: str) -> BoxPx:
    """The box of the pixels MuJoCo's segmentation render gives to `geom`."""
    r = mujoco.Renderer(sim.model, height=sim.config.camera.height_px,
                        width=sim.config.camera.width_px)  # fmt: skip
    r.enable_segmentation_rendering()
    r.update_scene(sim.data, camera="front")
    seg = r.render()
    r.close()
    gid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, geom)
    ys, xs = np.nonzero((seg[..., 0] == gid) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM))
    assert len(xs) > 100
    return BoxPx.from_corners(int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)


def test_a_rotated_box_is_drawn_and_boxed_with_the_same_rotation() -> None:
    crate = WorldObject(
        "crate", "crate", (Part(Shape.BOX, (0.6, 0.1, 0.3), (1.5, 0.0, 1.0), Material.WOOD, 0.6),)
    )
    sim = SimWorld(SimConfig(world=World(objects=(crate,)), start_pose=Pose(-0.5, 0.0, 1.0, 0.0)))
    truth = sim.render().truth.object("crate")
    assert truth.box_px is not None
    assert truth.box_px.iou(seen_box(sim, "crate/0")) > 0.9
    sim.close()


def test_the_obstacle_scenes_vase_hides_the_ball_from_the_orbit_behind_it_only() -> None:
    from sketchpilot.sim.scenes import Scene, scene_world

    camera = dataclasses.replace(SimConfig().camera, width_px=160, height_px=90)
    sim = SimWorld(SimConfig(camera=camera, world=scene_world(Scene.OBSTACLE)))
    try:
        seen = {}
        # 0.9 m from the ball at its height: due south (behind the vase), south-west, west.
        for azimuth_deg in (-90.0, -125.0, 180.0):
            a = math.radians(azimuth_deg)
            sim.place(facing(sim, "ball", 2.5 + 0.9 * math.cos(a), 0.6 + 0.9 * math.sin(a), 1.11))
            truth = sim.render().truth
            seen[azimuth_deg] = truth.object("ball").visible
            assert truth.object("vase").visible
    finally:
        sim.close()
    assert seen == {-90.0: False, -125.0: True, 180.0: True}
    assert scene_world(Scene.LAB).names == SimConfig().world.names
