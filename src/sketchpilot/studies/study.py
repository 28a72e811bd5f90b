"""A study as data, and the judge that scores a run against it.

A study file (TOML, see `study2.toml` and `study3.toml` beside this module) names the
time limit, whether a crash ends the run, the ordered targets and what "reached" means
for each, and optionally an object to collect images of. `StudyJudge` is pure: it is
fed the simulator's ground truth frame by frame and says when each target is reached,
in order, as the paper's Study 2 counted "targets reached".
"""

from __future__ import annotations

import enum
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from sketchpilot.errors import SketchpilotError
from sketchpilot.sim.truth import GroundTruth

BUILTIN_STUDIES = ("study2", "study3")


class StudyError(SketchpilotError):
    """A study file is missing or does not describe a valid study."""


class TargetKind(enum.Enum):
    FACE = "face"  # be at a distance from an object, with it centred in the camera view
    RETURN = "return"  # come back over the start point


@dataclass(frozen=True, slots=True)
class Target:
    """One step of a navigation study.

    FACE: the object is visible, its box centre within `centre_tolerance` of the image
    centre (as a fraction of the image width and height), and the camera is
    `distance_m` +- `distance_tolerance_m` from it. RETURN: within `radius_m` of the
    start point, horizontally. Either must hold for `hold_s`.
    """

    kind: TargetKind
    object: str | None = None
    distance_m: float = 1.0
    distance_tolerance_m: float = 0.5
    centre_tolerance: float = 0.15
    radius_m: float = 0.6
    hold_s: float = 0.5

    def __post_init__(self) -> None:
        if self.kind is TargetKind.FACE and not self.object:
            raise StudyError("a 'face' target needs the object's name")
        for name in ("distance_m", "distance_tolerance_m", "centre_tolerance", "radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise StudyError(f"target {name} must be a positive number, got {value!r}")
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise StudyError(f"target hold_s must be >= 0, got {self.hold_s!r}")

    @property
    def name(self) -> str:
        return self.object if self.kind is TargetKind.FACE and self.object else "start"


@dataclass(frozen=True, slots=True)
class Collect:
    """The object to collect a dataset of, and the label its images get."""

    object: str
    label: str


@dataclass(frozen=True, slots=True)
class StartPose:
    """Where the drone starts (world frame); a study without one uses the world's pad."""

    x_m: float
    y_m: float
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "yaw_deg"):
            if not math.isfinite(getattr(self, name)):
                raise StudyError(f"start {name} must be finite")


@dataclass(frozen=True, slots=True)
class Study:
    name: str
    title: str
    description: str
    time_limit_s: float
    end_on_crash: bool
    targets: tuple[Target, ...]
    collect: Collect | None
    start: StartPose | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise StudyError(f"time_limit_s must be positive, got {self.time_limit_s!r}")
        if not self.targets and self.collect is None:
            raise StudyError(f"study {self.name!r} has neither targets nor a collect section")


def load_study(name_or_path: str) -> Study:
    """A built-in study by name (study2, study3) or a study TOML file by path.

    Raises:
        StudyError: no such study, or the file is not a valid study.
    """
    if name_or_path in BUILTIN_STUDIES:
        text = resources.files(__package__).joinpath(f"{name_or_path}.toml").read_text("utf-8")
        source = name_or_path
    else:
        path = Path(name_or_path)
        if not path.is_file():
            known = ", ".join(BUILTIN_STUDIES)
            raise StudyError(f"no study {name_or_path!r}: give a study file or one of {known}")
        text = path.read_text("utf-8")
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{source}: not valid TOML: {exc}") from exc
    return parse_study(data, source=source)


def parse_study(data: dict[str, object], *, source: str = "<study>") -> Study:
    """Build a Study from parsed TOML. Raises StudyError with the offending field."""
    try:
        targets = []
        raw_targets = data.get("targets", [])
        if not isinstance(raw_targets, list):
            raise StudyError("'targets' must be an array of tables")
        for raw in raw_targets:
            if not isinstance(raw, dict):
                raise StudyError("each target must be a table")
            fields = dict(raw)
            kind = TargetKind(fields.pop("kind"))
            targets.append(Target(kind=kind, **fields))
        collect = None
        raw_collect = data.get("collect")
        if raw_collect is not None:
            if not isinstance(raw_collect, dict):
                raise StudyError("'collect' must be a table")
            collect = Collect(object=str(raw_collect["object"]), label=str(raw_collect["label"]))
        start = None
        raw_start = data.get("start")
        if isinstance(raw_start, dict) and "x_m" in raw_start:
            start = StartPose(
                x_m=float(raw_start["x_m"]),
                y_m=float(raw_start["y_m"]),
                yaw_deg=float(raw_start.get("yaw_deg", 0.0)),
            )
        return Study(
            name=str(data["name"]),
            title=str(data.get("title", data["name"])),
            description=str(data.get("description", "")),
            time_limit_s=float(data["time_limit_s"]),  # type: ignore[arg-type]
            end_on_crash=bool(data.get("end_on_crash", True)),
            targets=tuple(targets),
            collect=collect,
            start=start,
        )
    except StudyError as exc:
        raise StudyError(f"{source}: {exc}") from exc
    except (KeyError, TypeError, ValueError) as exc:
        raise StudyError(f"{source}: invalid study: {exc!r}") from exc


@dataclass(frozen=True, slots=True)
class TargetReached:
    index: int
    name: str
    time_s: float


class StudyJudge:
    """Says when each target of a study is reached, in order, from ground truth.

    `start_xy_m` is where the run started (world frame). `update` takes every rendered
    frame's ground truth with the image size and returns the target reached at that
    frame, if any.
    """

    def __init__(
        self, study: Study, start_xy_m: tuple[float, float], image_size_px: tuple[int, int]
    ) -> None:
        self._study = study
        self._start_xy_m = start_xy_m
        self._width_px, self._height_px = image_size_px
        self._next = 0
        self._holding_since_s: float | None = None
        self.reached: list[TargetReached] = []

    @property
    def done(self) -> bool:
        return self._next >= len(self._study.targets)

    @property
    def current(self) -> Target | None:
        return None if self.done else self._study.targets[self._next]

    def update(self, truth: GroundTruth) -> TargetReached | None:
        target = self.current
        if target is None:
            return None
        if not self._satisfied(target, truth):
            self._holding_since_s = None
            return None
        if self._holding_since_s is None:
            self._holding_since_s = truth.time_s
        if truth.time_s - self._holding_since_s < target.hold_s:
            return None
        event = TargetReached(self._next, target.name, truth.time_s)
        self.reached.append(event)
        self._next += 1
        self._holding_since_s = None
        return event

    def _satisfied(self, target: Target, truth: GroundTruth) -> bool:
        if target.kind is TargetKind.RETURN:
            dx = truth.pose.x_m - self._start_xy_m[0]
            dy = truth.pose.y_m - self._start_xy_m[1]
            return math.hypot(dx, dy) <= target.radius_m
        assert target.object is not None
        obj = truth.object(target.object)
        if not obj.visible or obj.box_px is None:
            return False
        if abs(obj.distance_m - target.distance_m) > target.distance_tolerance_m:
            return False
        off_x = abs(obj.box_px.cx - self._width_px / 2) / self._width_px
        off_y = abs(obj.box_px.cy - self._height_px / 2) / self._height_px
        return off_x <= target.centre_tolerance and off_y <= target.centre_tolerance
