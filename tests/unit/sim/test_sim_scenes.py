"""The simulator's named scenes, and `serve --sim-scene` choosing one."""

from __future__ import annotations

import argparse
import math

import pytest

from sketchpilot.clock import WallClock
from sketchpilot.drone.factory import add_drone_arguments, build_drone
from sketchpilot.drone.sim import SimDrone
from sketchpilot.sim.scenes import Scene, obstacle_world, scene_world


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_drone_arguments(parser)
    return parser.parse_args(argv)


def test_the_obstacle_scenes_vase_stands_on_the_cabinet_inside_an_orbit_of_the_ball() -> None:
    world = obstacle_world()
    vase = world.object("vase").parts[0]
    cabinet = world.object("cabinet").parts[0]
    bx, by, bz = world.object("ball").center_m
    low, high = vase.extent_m()
    # On the cabinet's top, about the ball's height, not touching it.
    assert low[2] == pytest.approx(cabinet.pos_m[2] + cabinet.size_m[2])
    assert low[2] < bz < high[2]
    from_ball_m = math.hypot(vase.pos_m[0] - bx, vase.pos_m[1] - by)
    assert from_ball_m - vase.size_m[0] > 0.11 + 0.05
    # The orbit's drone (0.9 m from the ball, hull 0.26 m) passes well clear of it.
    assert 0.9 - 0.26 - (from_ball_m + vase.size_m[0]) > 0.2
    lab = scene_world(Scene.LAB).names
    assert set(lab) < set(world.names) and "vase" not in lab


def test_sim_scene_picks_the_simulators_room() -> None:
    for argv, has_vase in (([], False), (["--sim-scene", "obstacle"], True)):
        handle = build_drone(parse(argv), WallClock())
        assert isinstance(handle.drone, SimDrone)
        assert ("vase" in handle.drone.config.world.names) is has_vase
    with pytest.raises(SystemExit):
        parse(["--sim-scene", "garden"])
