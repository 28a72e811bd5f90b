"""Choosing MuJoCo's OpenGL backend."""

from __future__ import annotations

import ctypes.util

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
