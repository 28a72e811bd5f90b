"""`sketchpilot emulate DRONE`: run the simulator behind a real drone's protocol.

Each emulator module listed in `_EMULATOR_MODULES` has a `register_emulator(subparsers)`
function that adds its own subcommands (`ardrone`, `tello`, `px4`, `ardupilot`).
"""

from __future__ import annotations

import argparse
import importlib
from typing import Any

_EMULATOR_MODULES: tuple[str, ...] = (
    "sketchpilot.sim.emulate.ardrone",
    "sketchpilot.sim.emulate.tello",
    "sketchpilot.sim.emulate.mavlink",
)


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "emulate",
        help="run the simulator behind a real drone's protocol (for client software and tests)",
        description=(
            "Put the built-in simulator behind a real drone's wire protocol on this machine, so "
            "that sketchpilot's drivers, or any other client software for that drone, can fly "
            "it with no hardware."
        ),
    )
    drones = parser.add_subparsers(dest="drone", metavar="DRONE", required=True)
    for name in _EMULATOR_MODULES:
        importlib.import_module(name).register_emulator(drones)
