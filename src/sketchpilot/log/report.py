"""The report of a flight: the study metrics and two figures, from its flight log.

- `flight_metrics`: duration, distance flown, crashes, targets reached (with the time of
  each), images collected, view coverage: what the paper's studies measured.
- ``flight_path.png``: the path seen from above with the start, the targets and the
  crashes marked, like the paper's path figure (Study 2).
- ``timeline.png``: altitude, commands, tracker PSR and mode over time.

The path comes from the simulator's ground truth when the log has it; otherwise it is
dead-reckoned from the telemetry's body velocities and heading (a real drone has no
position), which drifts. Figures are drawn with matplotlib's Agg backend on Figure
objects of their own: no pyplot, no global state, no display needed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from sketchpilot.dataset.stats import view_coverage
from sketchpilot.dataset.store import write_atomic

if TYPE_CHECKING:
    from matplotlib.figure import Figure
from sketchpilot.drone.api import DroneState
from sketchpilot.errors import CollectionError, FlightLogError

from .messages import EventKind
from .reader import FlightRecord

FLIGHT_PATH_PNG = "flight_path.png"
TIMELINE_PNG = "timeline.png"
METRICS_JSON = "metrics.json"
FLIGHT_PATH_SIZE_PX = (800, 800)
TIMELINE_SIZE_PX = (1000, 800)
_DPI = 100
# A telemetry CRASHED state within this time of a crash event is the same crash.
_SAME_CRASH_S = 1.0
# Faster than this between two poses is a teleport (a reset), not flight.
_MAX_SPEED_M_S = 10.0


@dataclass(frozen=True, slots=True)
class TargetResult:
    """A target of the flight and when it was reached (seconds from the start), if it was."""

    name: str
    reached_s: float | None


@dataclass(frozen=True, slots=True)
class FlightMetrics:
    """What a flight achieved. Times are seconds from the log's first message."""

    duration_s: float
    distance_m: float
    path_source: str  # "ground truth", "telemetry" or "none"
    crashes: int
    crash_times_s: tuple[float, ...]
    targets: tuple[TargetResult, ...]
    images: int
    coverage: float
    mean_psr: float | None
    complete: bool

    @property
    def targets_reached(self) -> int:
        return sum(t.reached_s is not None for t in self.targets)

    def to_json(self) -> dict[str, Any]:
        return {
            "duration_s": self.duration_s,
            "distance_m": self.distance_m,
            "path_source": self.path_source,
            "crashes": self.crashes,
            "crash_times_s": list(self.crash_times_s),
            "targets_total": len(self.targets),
            "targets_reached": self.targets_reached,
            "targets": [{"name": t.name, "reached_s": t.reached_s} for t in self.targets],
            "images": self.images,
            "coverage": self.coverage,
            "mean_psr": self.mean_psr,
            "log_complete": self.complete,
        }


def flight_path(record: FlightRecord) -> tuple[npt.NDArray[np.float64], str]:
    """The flight's positions as (N, 4) rows of (time_s, x_m, y_m, z_m), and their source."""
    if record.truths:
        rows = [
            (s.time_s, s.value.pose.x_m, s.value.pose.y_m, s.value.pose.z_m) for s in record.truths
        ]
        return np.array(rows, dtype=np.float64), "ground truth"
    if len(record.telemetry) < 2:
        return np.zeros((0, 4)), "none"
    # Dead reckoning: rotate the body FLU velocity by the heading into the world frame.
    rows = [(record.telemetry[0].time_s, 0.0, 0.0, record.telemetry[0].value.altitude_m)]
    x = y = 0.0
    for prev, cur in zip(record.telemetry, record.telemetry[1:], strict=False):
        dt = cur.time_s - prev.time_s
        t = prev.value
        c, s = math.cos(t.yaw_rad), math.sin(t.yaw_rad)
        x += (c * t.vx_m_s - s * t.vy_m_s) * dt
        y += (s * t.vx_m_s + c * t.vy_m_s) * dt
        rows.append((cur.time_s, x, y, cur.value.altitude_m))
    return np.array(rows, dtype=np.float64), "telemetry"


def _flown_steps_m(path: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The length of each step of the path, with jumps no drone flies set to 0.

    A reset after a crash moves the simulated drone back to its start at once; that jump
    is not distance flown.
    """
    if len(path) < 2:
        return np.zeros(0)
    steps: npt.NDArray[np.float64] = np.linalg.norm(np.diff(path[:, 1:], axis=0), axis=1)
    dt = np.diff(path[:, 0])
    steps[steps > _MAX_SPEED_M_S * np.maximum(dt, 0.0) + 0.05] = 0.0
    return steps


def _moved(path: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    moved: npt.NDArray[np.bool_] = np.linalg.norm(np.diff(path[:, 1:], axis=0), axis=1) > 0
    return moved


def _crash_times(record: FlightRecord) -> list[float]:
    events = [e.time_s for e in record.events if e.value.kind is EventKind.CRASH]
    extra: list[float] = []
    was_crashed = False
    for sample in record.telemetry:
        crashed = sample.value.state is DroneState.CRASHED
        if (
            crashed
            and not was_crashed
            and all(abs(sample.time_s - t) > _SAME_CRASH_S for t in events)
        ):
            extra.append(sample.time_s)
        was_crashed = crashed
    return sorted(events + extra)


def flight_metrics(record: FlightRecord) -> FlightMetrics:
    start, end = record.start_s, record.end_s
    if start is None or end is None:
        raise FlightLogError(f"{record.path} holds no messages: nothing to report")
    path, source = flight_path(record)
    distance = float(np.sum(_flown_steps_m(path)))
    reached: dict[str, float] = {}
    for e in record.events:
        if e.value.kind is EventKind.TARGET_REACHED and e.value.target:
            reached.setdefault(e.value.target, e.time_s - start)
    names = list(dict.fromkeys([t.value.name for t in record.targets] + list(reached)))
    samples = [s.value for s in record.samples]
    azimuths = [a for a in (s.view_azimuth_rad for s in samples) if a is not None]
    crash_times = _crash_times(record)
    return FlightMetrics(
        duration_s=end - start,
        distance_m=distance,
        path_source=source,
        crashes=len(crash_times),
        crash_times_s=tuple(t - start for t in crash_times),
        targets=tuple(TargetResult(n, reached.get(n)) for n in names),
        images=len(samples),
        coverage=view_coverage(azimuths),
        mean_psr=sum(s.psr for s in samples) / len(samples) if samples else None,
        complete=record.complete,
    )


def _save(figure: Figure, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=_DPI, format="png")


def draw_flight_path(record: FlightRecord, path: Path) -> None:
    """Write the top-down path figure (FLIGHT_PATH_SIZE_PX) to `path`."""
    from matplotlib.figure import Figure  # loaded when a figure is drawn

    points, source = flight_path(record)
    figure = Figure(figsize=(FLIGHT_PATH_SIZE_PX[0] / _DPI, FLIGHT_PATH_SIZE_PX[1] / _DPI))
    ax = figure.add_subplot()
    target_names = {t.value.name for t in record.targets}
    if record.truths:
        for obj in record.truths[0].value.objects:
            if obj.name in target_names:
                continue
            ox, oy, _ = obj.position_m
            ax.plot(ox, oy, "s", color="0.6", markersize=6)
            ax.annotate(
                obj.name, (ox, oy), textcoords="offset points", xytext=(5, -10), color="0.4"
            )
    if len(points):
        # Break the line at resets rather than draw a jump nobody flew.
        jumps = np.flatnonzero((_flown_steps_m(points) == 0) & _moved(points)) + 1
        xy = np.insert(points[:, 1:3], jumps, np.nan, axis=0)
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", linewidth=1.5, label="path")
        ax.plot(points[0, 1], points[0, 2], "o", color="tab:green", markersize=10, label="start")
        ax.plot(points[-1, 1], points[-1, 2], "s", color="tab:blue", markersize=7, label="end")
        for i, t in enumerate(_crash_times(record)):
            k = min(int(np.searchsorted(points[:, 0], t)), len(points) - 1)
            ax.plot(
                points[k, 1],
                points[k, 2],
                "X",
                color="tab:red",
                markersize=12,
                label="crash" if i == 0 else None,
            )
    for i, target in enumerate(record.targets):
        mark = target.value
        ax.plot(
            mark.x_m,
            mark.y_m,
            "*",
            color="tab:orange",
            markersize=16,
            label="target" if i == 0 else None,
        )
        ax.annotate(mark.name, (mark.x_m, mark.y_m), textcoords="offset points", xytext=(6, 6))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Flight path, seen from above ({source})")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        # Below the axes, where it hides no part of the path.
        figure.subplots_adjust(bottom=0.16)
        figure.legend(loc="lower center", ncol=5)
    _save(figure, path)


def draw_timeline(record: FlightRecord, path: Path) -> None:
    """Write the timeline figure (TIMELINE_SIZE_PX) to `path`."""
    from matplotlib.figure import Figure  # loaded when a figure is drawn

    start = record.start_s or 0.0
    figure = Figure(figsize=(TIMELINE_SIZE_PX[0] / _DPI, TIMELINE_SIZE_PX[1] / _DPI))
    alt, cmd, psr, mode = figure.subplots(4, 1, sharex=True)
    if record.telemetry:
        alt.plot(
            [s.time_s - start for s in record.telemetry],
            [s.value.altitude_m for s in record.telemetry],
            label="telemetry",
        )
    if record.truths:
        alt.plot(
            [s.time_s - start for s in record.truths],
            [s.value.pose.z_m for s in record.truths],
            "--",
            label="ground truth",
        )
    alt.set_ylabel("altitude (m)")
    if record.commands:
        times = [c.time_s - start for c in record.commands]
        for axis in ("roll", "pitch", "vz", "yaw_rate"):
            cmd.plot(times, [getattr(c.value.command, axis) for c in record.commands], label=axis)
    cmd.set_ylim(-1.1, 1.1)
    cmd.set_ylabel("command")
    if record.tracks:
        times = [t.time_s - start for t in record.tracks]
        values = [t.value.result.psr for t in record.tracks]
        psr.plot(times, values, color="tab:purple", linewidth=1)
        lost = [
            v if not t.value.result.ok else np.nan
            for t, v in zip(record.tracks, values, strict=True)
        ]
        psr.plot(times, lost, ".", color="tab:red", markersize=3, label="not ok")
    psr.set_ylabel("PSR")
    modes = [e for e in record.events if e.value.kind is EventKind.MODE and e.value.mode]
    if modes:
        names = list(dict.fromkeys(e.value.mode or "" for e in modes))
        end = (record.end_s or start) - start
        xs = [e.time_s - start for e in modes] + [end]
        ys = [names.index(e.value.mode or "") for e in modes]
        mode.step(xs, ys + ys[-1:], where="post")
        mode.set_yticks(range(len(names)), names)
    for crash in _crash_times(record):
        for ax in (alt, cmd, psr, mode):
            ax.axvline(crash - start, color="tab:red", linestyle=":")
    mode.set_ylabel("mode")
    mode.set_xlabel("time (s)")
    for ax in (alt, cmd, psr):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize="small")
    figure.align_ylabels()
    _save(figure, path)


def write_report(record: FlightRecord, out_dir: Path) -> FlightMetrics:
    """Write flight_path.png, timeline.png and metrics.json into out_dir.

    Raises:
        FlightLogError: the log holds no messages, or out_dir cannot be written.
    """
    metrics = flight_metrics(record)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        draw_flight_path(record, out / FLIGHT_PATH_PNG)
        draw_timeline(record, out / TIMELINE_PNG)
        write_atomic(out / METRICS_JSON, json.dumps(metrics.to_json(), indent=2).encode())
    except (OSError, CollectionError) as exc:
        raise FlightLogError(f"cannot write the report in {out}: {exc}") from None
    return metrics
