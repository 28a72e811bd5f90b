"""Choosing MuJoCo's OpenGL backend."""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys

import pytest

from sketchpilot.sim.gl import choose_backend


def test_a_backend_the_user_chose_is_kept() -> None:
    assert choose_backend({"MUJOCO_GL": "osmesa"}) == "osmesa"
    assert choose_backend({"MUJOCO_GL": " egl "}) == "egl"


def test_without_a_choice_egl_is_used_where_mesa_provides_it() -> None:
    expected = "egl"
    if ctypes.util.find_library("EGL") is None and ctypes.util.find_library("OSMesa"):
        expected = "osmesa"
    assert choose_backend({}) == expected
    assert choose_backend({"MUJOCO_GL": ""}) == expected


@pytest.mark.skipif(ctypes.util.find_library("OSMesa") is None, reason="needs libOSMesa")
def test_the_osmesa_backend_renders_and_exits_cleanly_without_an_explicit_close() -> None:
    # MuJoCo's OSMesa renderer used to raise from __del__ at interpreter exit when it was
    # not closed first; the camera's finalizer closes it while it still can.
    script = (
        "from sketchpilot.sim.config import SimConfig\n"
        "from sketchpilot.sim.engine import SimWorld\n"
        "import dataclasses\n"
        "cam = dataclasses.replace(SimConfig().camera, width_px=64, height_px=36)\n"
        "world = SimWorld(SimConfig(camera=cam))  # alive until the interpreter exits\n"
        "frame = world.render()\n"
        "print(frame.image.shape, int(frame.image.std() > 5))\n"
    )
    # This process chose EGL, and MuJoCo told PyOpenGL so through the environment.
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["MUJOCO_GL"] = "osmesa"
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "(36, 64, 3) 1"
    assert "Exception ignored" not in done.stderr and "Error" not in done.stderr
