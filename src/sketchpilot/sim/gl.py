"""MuJoCo, imported after choosing its OpenGL backend.

MuJoCo picks its OpenGL backend from the `MUJOCO_GL` environment variable when it is
first imported. sketchpilot renders offscreen on the CPU, so it defaults to EGL (Mesa)
unless the user chose a backend (`MUJOCO_GL=osmesa` is the fallback where EGL is
missing). Modules that use MuJoCo import it from here: `from sketchpilot.sim.gl import
mujoco`. Setting a process's environment is a side effect, so the parent process never
imports this module; the simulator's child process, tests and benchmarks do.
"""

from __future__ import annotations

import os

# Only a default: a backend the user set is kept.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

__all__ = ["mujoco"]
