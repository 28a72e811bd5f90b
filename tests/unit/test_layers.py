"""The layers of ARCHITECTURE.md, checked from the source's imports (parsed, not run).

The core (control, vision, dataset, drone, sim) knows nothing of its front ends (web,
studies, fleet); the flight log only listens, so it knows nothing of control; no module
imports `sketchpilot.cli`, the composition root; the simulator's ground truth reaches
only the few places that evaluate a run, on the frames themselves.
"""

from __future__ import annotations

import ast
from pathlib import Path

import sketchpilot

PACKAGE = Path(sketchpilot.__file__).parent
FRONT_ENDS = ("web", "studies", "fleet")
CORE = ("control", "vision", "dataset", "drone", "sim")
# The simulator's ground truth types. Outside sim/ (which makes them) they travel on each
# frame (`Frame.truth`, None from every real driver), and only these may name them:
TRUTH = "sketchpilot.sim.truth"
TRUTH_READERS = (
    "drone/api.py",  # the frame's optional field
    "drone/sim.py",  # the simulated drone fills it
    "control/headless.py",  # scripted runs on the simulator: select by name, trace
    "dataset/",  # a simulated run's true boxes and poses in the annotations
    "log/",  # recorded beside each frame, for the studies' reports
    "studies/",  # the studies' scoring
)
# A module over this many lines is doing more than one job (STYLE.md: about 400).
MAX_LINES = 400
# Modules still over the limit, with the line count they may not grow beyond. Shrink
# this list; never add to it.
OVERSIZED = {
    "sim/engine.py": 440,
    "sim/world.py": 450,
    "sim/process.py": 540,
    "sim/emulate/ardrone.py": 540,
    "drone/ardrone/at.py": 460,
    "drone/ardrone/session.py": 420,
    "drone/tello/session.py": 435,
    "vision/default.py": 420,
    "control/autopilot.py": 500,
    "dataset/reconstruct.py": 470,
}


def _modules() -> dict[str, Path]:
    return {
        ".".join(p.relative_to(PACKAGE.parent).with_suffix("").parts): p
        for p in PACKAGE.rglob("*.py")
    }


def _imports(module: str, path: Path) -> set[str]:
    """Every sketchpilot module `module` imports, at the top or inside a function."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                found.add(".".join([*base, *([node.module] if node.module else [])]))
            elif node.module is not None:
                found.add(node.module)
    return {name for name in found if name.split(".")[0] == "sketchpilot"}


def _area(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _offences(importers: tuple[str, ...], imported: tuple[str, ...]) -> list[str]:
    offences = []
    for module, path in sorted(_modules().items()):
        if _area(module) in importers:
            offences += [
                f"{module} imports {name}"
                for name in sorted(_imports(module, path))
                if _area(name) in imported
            ]
    return offences


def test_the_import_parser_sees_relative_and_absolute_imports() -> None:
    modules = _modules()
    live = _imports("sketchpilot.log.live", modules["sketchpilot.log.live"])
    assert "sketchpilot.log.mcap" in live and "sketchpilot.clock" in live
    assert "sketchpilot.web.hub" in _imports("sketchpilot.web.app", modules["sketchpilot.web.app"])


def test_the_core_imports_nothing_from_the_front_ends() -> None:
    assert _offences(CORE, FRONT_ENDS) == []


def test_the_flight_log_imports_nothing_from_control() -> None:
    assert _offences(("log",), ("control", *FRONT_ENDS)) == []


def test_the_web_server_imports_nothing_from_the_studies() -> None:
    assert _offences(("web",), ("studies",)) == []


def test_nothing_imports_the_composition_root() -> None:
    offences = [
        f"{module} imports sketchpilot.cli"
        for module, path in _modules().items()
        if module not in ("sketchpilot.cli", "sketchpilot.__main__")
        and "sketchpilot.cli" in _imports(module, path)
    ]
    assert offences == []


def test_ground_truth_reaches_only_the_places_that_evaluate_a_run() -> None:
    offences = []
    for module, path in sorted(_modules().items()):
        name = path.relative_to(PACKAGE).as_posix()
        if _area(module) == "sim" or name.startswith(TRUTH_READERS):
            continue
        if TRUTH in _imports(module, path):
            offences.append(f"{module} imports {TRUTH}")
    assert offences == []


def test_modules_stay_small() -> None:
    too_long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        name = path.relative_to(PACKAGE).as_posix()
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > OVERSIZED.get(name, MAX_LINES):
            too_long.append(f"{name}: {lines} lines")
    assert too_long == []
