"""The `sketchpilot` command line: the composition root.

Each area adds its subcommands through a `register(subparsers)` function in its own
`cli` module, listed in `_COMMAND_MODULES`; the handler it sets as `func` receives the
parsed arguments and returns the exit status. Errors meant for the user are raised as
`UsageError` (exit status 2) or `SketchpilotError` (exit status 1) and printed as one
line, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
from collections.abc import Sequence

from sketchpilot import __version__
from sketchpilot.errors import SketchpilotError, UsageError

# Modules with a `register(subparsers)` function, in the order --help lists them.
_COMMAND_MODULES: tuple[str, ...] = (
    "sketchpilot.web.cli",
    "sketchpilot.fleet.cli",
    "sketchpilot.dataset.cli",
    "sketchpilot.control.cli",
    "sketchpilot.log.cli",
    "sketchpilot.sim.emulate.cli",
    "sketchpilot.sim.cli",
    "sketchpilot.vision.cli",
    "sketchpilot.studies.cli",
)

__all__ = ["UsageError", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sketchpilot",
        description=(
            "Fly a quadcopter by sketching, select an object on the live camera view, and let "
            "the drone track it and photograph it from every side. Runs on a built-in "
            "simulator by default; also drives a Parrot AR.Drone 2.0 and a DJI/Ryze Tello."
        ),
    )
    parser.add_argument("--version", action="version", version=f"sketchpilot {__version__}")
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    # A service manager's SIGTERM stops sketchpilot as Ctrl-C does: the drone is told to
    # land and the simulator's process and shared memory are released.
    signal.signal(signal.SIGTERM, _stop_like_ctrl_c)
    try:
        return int(func(args))
    except UsageError as exc:
        print(f"sketchpilot {args.command}: {exc}", file=sys.stderr)
        return 2
    except SketchpilotError as exc:
        print(f"sketchpilot {args.command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


def _stop_like_ctrl_c(signum: int, frame: object) -> None:
    # As Ctrl-C: inside asyncio.run, its own SIGINT handler cancels the main task at its
    # next await, and every task's cleanup runs. A KeyboardInterrupt raised here instead
    # lands wherever the main thread is, perhaps inside the event loop's own code or a
    # task's cleanup (a serve stopped so at times took more than 30 s to exit); it stays
    # only where SIGINT has no Python handler (ignored, as by a shell that started
    # sketchpilot in the background, or the system's default).
    if signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, signal.SIG_DFL, None):
        raise KeyboardInterrupt
    signal.raise_signal(signal.SIGINT)
