"""Named rooms for the simulator, for `sketchpilot serve --sim-scene NAME`.

- `lab`: `world.default_world()`, the paper-like lab.
- `obstacle`: the same lab with a vase standing on the cabinet beside the soccer ball,
  on its south side. An orbit around the ball (0.9 m from it) passes behind the vase:
  for about 20 degrees of the circle the ball is fully hidden, for a few more partly,
  so the orbit has to lose it, search, and find it again on the other side. The vase
  stands inside the orbit (0.5 m of clear air between it and the circling drone's
  hull), so a drone that holds its orbit never touches it.
"""

from __future__ import annotations

import dataclasses
import enum

from sketchpilot.sim.world import Material, Part, Shape, World, WorldObject, default_world

# The vase: 0.18 m across and 0.3 m tall (the ball is 0.22 m across), standing on the
# cabinet's top (1.0 m) 0.33 m south of the ball's centre.
VASE_RADIUS_M = 0.09
VASE_HALF_HEIGHT_M = 0.15
VASE_FROM_BALL_M = 0.33


class Scene(enum.Enum):
    """A named room (see the module docstring)."""

    LAB = "lab"
    OBSTACLE = "obstacle"


def obstacle_world() -> World:
    """The lab with a vase beside the ball (see the module docstring)."""
    world = default_world()
    cabinet = world.object("cabinet").parts[0]
    top_z = cabinet.pos_m[2] + cabinet.size_m[2]
    bx, by, _ = world.object("ball").center_m
    vase = WorldObject(
        "vase",
        "vase",
        (
            Part(
                Shape.CYLINDER,
                (VASE_RADIUS_M, VASE_HALF_HEIGHT_M),
                (bx, by - VASE_FROM_BALL_M, top_z + VASE_HALF_HEIGHT_M),
                Material.POT,
            ),
        ),
    )
    return dataclasses.replace(world, objects=(*world.objects, vase))


def scene_world(scene: Scene) -> World:
    """The world of a named scene."""
    if scene is Scene.OBSTACLE:
        return obstacle_world()
    return default_world()
