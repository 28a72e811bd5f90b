"""A study as data, and the judge that scores a run against it.

A study file (TOML, see `study1.toml`, `study2.toml` and `study3.toml` beside this
module) names the time limit, whether a crash ends the run, the ordered targets and what
"reached" means for each, optionally an object to collect images of, the conditions a
participant flies it in (the paper's within-subject designs) and the training time
before each. `StudyJudge` is pure: it is fed the simulator's ground truth frame by frame
and says when each target is reached, in order, as the paper counted "targets reached".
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

BUILTIN_STUDIES = ("study1", "study2", "study3")
# A landed drone: its centre sits this low (the pad is 2 cm, the hull 5 cm half-height).
LANDED_BELOW_M = 0.25


class StudyError(SketchpilotError):
    """A study file is missing or does not describe a valid study."""


class TargetKind(enum.Enum):
    FACE = "face"  # be at a distance from an object, with it centred in the camera view
    RETURN = "return"  # come back over the start point
    TAKEOFF = "takeoff"  # be in the air, above height_m
    WAYPOINT = "waypoint"  # pass over a point of the room (a gate of a circuit)
    LAND = "land"  # be landed near a point of the room


class Interface(enum.Enum):
    """How a participant flies in a condition."""

    SKETCH = "sketch"  # the three sketch pads (and the selection, when allowed)
    JOYSTICK = "joystick"  # twin sticks (on screen or a gamepad), no assistance


@dataclass(frozen=True, slots=True)
class Target:
    """One step of a study.

    FACE: the object is visible, its box centre within `centre_tolerance` of the image
    centre (as a fraction of the image width and height), and the camera is
    `distance_m` +- `distance_tolerance_m` from it; with `approach_deg`, the camera must
    also be on that side of the object: its azimuth around the object (world frame,
    degrees anticlockwise from east, +x) within `approach_tolerance_deg` of it, which is
    what "facing" a wall-mounted alarm means, and what makes each target of a study
    need its own viewpoint. RETURN: within `radius_m` of the start point, horizontally.
    TAKEOFF: airborne above `height_m`. WAYPOINT: within `radius_m` of (x_m, y_m),
    horizontally, at any height. LAND: landed within `radius_m` of (x_m, y_m). Each must
    hold for `hold_s`. `label` names a waypoint or landing spot in the page.
    """

    kind: TargetKind
    object: str | None = None
    distance_m: float = 1.0
    distance_tolerance_m: float = 0.5
    centre_tolerance: float = 0.15
    radius_m: float = 0.6
    hold_s: float = 0.5
    approach_deg: float | None = None
    approach_tolerance_deg: float = 35.0
    x_m: float | None = None
    y_m: float | None = None
    height_m: float = 0.5
    label: str | None = None

    def __post_init__(self) -> None:
        if self.kind is TargetKind.FACE and not self.object:
            raise StudyError("a 'face' target needs the object's name")
        if self.kind in (TargetKind.WAYPOINT, TargetKind.LAND) and (
            self.x_m is None or self.y_m is None
        ):
            raise StudyError(f"a '{self.kind.value}' target needs x_m and y_m")
        positive = ("distance_m", "distance_tolerance_m", "centre_tolerance", "radius_m")
        for name in (*positive, "approach_tolerance_deg", "height_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise StudyError(f"target {name} must be a positive number, got {value!r}")
        for name in ("approach_deg", "x_m", "y_m"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise StudyError(f"target {name} must be a finite number, got {value!r}")
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise StudyError(f"target hold_s must be >= 0, got {self.hold_s!r}")

    @property
    def name(self) -> str:
        if self.label:
            return self.label
        if self.kind is TargetKind.FACE and self.object:
            return self.object
        return {TargetKind.RETURN: "start", TargetKind.TAKEOFF: "take off"}.get(
            self.kind, self.kind.value
        )


@dataclass(frozen=True, slots=True)
class Condition:
    """One condition of a within-subject study: how the participant flies.

    selection: whether the participant may draw a box around an object (and so use
    tracking and the assisted modes) in this condition.
    """

    name: str
    title: str
    interface: Interface
    selection: bool
    instructions: str = ""

    def __post_init__(self) -> None:
        if not self.name or not self.name.replace("+", "").replace("-", "").isalnum():
            raise StudyError(f"a condition name must be letters, digits, + or -, got {self.name!r}")
        if self.interface is Interface.JOYSTICK and self.selection:
            raise StudyError(f"condition {self.name!r}: the joystick condition has no selection")


# The paper's Study 2 and 3 design: the sketch interface (SUI) against a joystick.
DEFAULT_CONDITIONS = (
    Condition("sui", "Sketch interface", Interface.SKETCH, True),
    Condition("joystick", "Joystick", Interface.JOYSTICK, False),
)
# Sec. 4 of the paper: "users were trained in the usage of each control paradigm for
# five minutes before commencement of testing".
DEFAULT_TRAINING_S = 300.0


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
    conditions: tuple[Condition, ...] = DEFAULT_CONDITIONS
    training_s: float = DEFAULT_TRAINING_S

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise StudyError(f"time_limit_s must be positive, got {self.time_limit_s!r}")
        if not self.targets and self.collect is None:
            raise StudyError(f"study {self.name!r} has neither targets nor a collect section")
        if not self.conditions:
            raise StudyError(f"study {self.name!r} has no conditions")
        names = [c.name for c in self.conditions]
        if len(set(names)) != len(names):
            raise StudyError(f"study {self.name!r} repeats a condition name: {names}")
        if not (math.isfinite(self.training_s) and self.training_s >= 0):
            raise StudyError(f"training_s must be 0 or more, got {self.training_s!r}")

    def condition(self, name: str) -> Condition:
        """The condition called `name`. Raises StudyError naming the study's conditions."""
        for condition in self.conditions:
            if condition.name == name:
                return condition
        known = ", ".join(c.name for c in self.conditions)
        raise StudyError(f"study {self.name!r} has no condition {name!r} (it has: {known})")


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
        conditions: tuple[Condition, ...] = DEFAULT_CONDITIONS
        raw_conditions = data.get("conditions")
        if raw_conditions is not None:
            if not isinstance(raw_conditions, list):
                raise StudyError("'conditions' must be an array of tables")
            conditions = tuple(_condition(raw) for raw in raw_conditions)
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
            conditions=conditions,
            training_s=float(data.get("training_s", DEFAULT_TRAINING_S)),  # type: ignore[arg-type]
        )
    except StudyError as exc:
        raise StudyError(f"{source}: {exc}") from exc
    except (KeyError, TypeError, ValueError) as exc:
        raise StudyError(f"{source}: invalid study: {exc!r}") from exc


def _condition(raw: object) -> Condition:
    if not isinstance(raw, dict):
        raise StudyError("each condition must be a table")
    name = str(raw["name"])
    return Condition(
        name=name,
        title=str(raw.get("title", name)),
        interface=Interface(raw.get("interface", "sketch")),
        selection=bool(raw.get("selection", raw.get("interface", "sketch") == "sketch")),
        instructions=str(raw.get("instructions", "")),
    )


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
        pose = truth.pose
        if target.kind is TargetKind.TAKEOFF:
            return pose.z_m >= target.height_m
        if target.kind is TargetKind.RETURN:
            centre = self._start_xy_m
        elif target.kind in (TargetKind.WAYPOINT, TargetKind.LAND):
            assert target.x_m is not None and target.y_m is not None
            centre = (target.x_m, target.y_m)
        else:
            return self._facing(target, truth)
        near = math.hypot(pose.x_m - centre[0], pose.y_m - centre[1]) <= target.radius_m
        return near and (target.kind is not TargetKind.LAND or pose.z_m <= LANDED_BELOW_M)

    def _facing(self, target: Target, truth: GroundTruth) -> bool:
        assert target.object is not None
        obj = truth.object(target.object)
        if not obj.visible or obj.box_px is None:
            return False
        if abs(obj.distance_m - target.distance_m) > target.distance_tolerance_m:
            return False
        if target.approach_deg is not None:
            # The drone's azimuth around the object is the object's bearing turned round.
            around_deg = math.degrees(obj.bearing_rad + math.pi)
            if angle_off_deg(around_deg, target.approach_deg) > target.approach_tolerance_deg:
                return False
        off_x = abs(obj.box_px.cx - self._width_px / 2) / self._width_px
        off_y = abs(obj.box_px.cy - self._height_px / 2) / self._height_px
        return off_x <= target.centre_tolerance and off_y <= target.centre_tolerance


def angle_off_deg(a_deg: float, b_deg: float) -> float:
    """The unsigned difference of two angles, in [0, 180] degrees."""
    return abs((a_deg - b_deg + 180.0) % 360.0 - 180.0)
