"""The command line starts without the heavy libraries: COLMAP, SciPy's statistics,
Matplotlib and MuJoCo load only in the commands that use them.

Each costs start-up time on every command (`sketchpilot --help` spent a second in
pycolmap alone) and memory in the long-running server (COLMAP and Matplotlib held
~160 MB of a simulator `serve`)."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("pycolmap", "scipy.stats", "matplotlib", "mujoco")

_CHILD = """
import json, sys
from sketchpilot.cli import build_parser
build_parser()
import sketchpilot.web.app
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)))
"""


def test_building_the_command_line_and_the_web_app_loads_no_heavy_library() -> None:
    done = subprocess.run(
        [sys.executable, "-c", _CHILD.format(heavy=HEAVY)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert json.loads(done.stdout) == []


def test_the_check_sees_a_heavy_library_when_one_is_loaded() -> None:
    child = _CHILD.format(heavy=HEAVY).replace("build_parser()", "build_parser()\nimport pycolmap")
    done = subprocess.run(
        [sys.executable, "-c", child], capture_output=True, text=True, timeout=60, check=True
    )
    assert json.loads(done.stdout) == ["pycolmap"]
