"""MuJoCo, imported after choosing its OpenGL backend.

MuJoCo picks its OpenGL backend from the `MUJOCO_GL` environment variable when it is
first imported. sketchpilot renders offscreen on the CPU, so unless the user chose a
backend it takes EGL (Mesa's `libEGL`), or OSMesa (`libOSMesa`) where EGL is not
installed. Modules that use MuJoCo import it from here: `from sketchpilot.sim.gl import
mujoco`. Setting a process's environment is a side effect, so the parent process of the
simulator never imports this module; the simulator's child process, tests and
benchmarks do.
"""

from __future__ import annotations

import ctypes.util
import os


def choose_backend(environ: dict[str, str] | os._Environ[str]) -> str:
    """The MUJOCO_GL value to use: the user's, else egl, else osmesa where only it exists."""
    chosen = environ.get("MUJOCO_GL", "").strip()
    if chosen:
        return chosen
    if ctypes.util.find_library("EGL") is None and ctypes.util.find_library("OSMesa"):
        return "osmesa"
    return "egl"


os.environ["MUJOCO_GL"] = choose_backend(os.environ)

import mujoco  # noqa: E402  (must follow the backend choice)

__all__ = ["choose_backend", "mujoco"]
