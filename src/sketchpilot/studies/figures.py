"""The paper's figures for a study's results (`sketchpilot study analyze --out DIR`):

- time_per_participant.png: each participant's time in each condition (the paper's
  Figure 4; crashes and overtime at the time limit);
- ratings.png: the difficulty rating per condition, mean and standard deviation (the
  paper's Figure 2), and the raw NASA-TLX where it was asked;
- flight_paths.png: every run's path seen from above, coloured by condition (the
  paper's Figure 3), from the runs' flight logs.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sketchpilot.errors import FlightLogError
from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.report import flight_path

from .analysis import Analysis
from .results import ResultRow

log = logging.getLogger(__name__)

_DPI = 100
_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:orange")


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=_DPI, format="png")
    return path


def write_figures(
    analysis: Analysis, rows: list[ResultRow], data_dir: Path, out_dir: Path
) -> list[Path]:
    """Draw the three figures into `out_dir` and return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(analysis.conditions)
    colour = {n: _COLOURS[i % len(_COLOURS)] for i, n in enumerate(names)}
    last = {(r.participant, r.condition): r for r in rows if r.study == analysis.study}
    participants = list(dict.fromkeys(p for p, _ in last))
    written = []

    figure = Figure(figsize=(8, 4))
    ax = figure.add_subplot()
    width = 0.8 / max(1, len(names))
    x = np.arange(len(participants))
    for i, name in enumerate(names):
        times = [last[(p, name)].time_s if (p, name) in last else np.nan for p in participants]
        ax.bar(x + i * width, times, width, label=name, color=colour[name])
    ax.set_xticks(x + width * (len(names) - 1) / 2, participants, rotation=45, ha="right")
    ax.set_ylabel("time (s; crash or overtime = limit)")
    ax.set_title(f"{analysis.study}: time per participant")
    ax.legend()
    figure.tight_layout()
    written.append(_save(figure, out_dir / "time_per_participant.png"))

    figure = Figure(figsize=(6, 4))
    ax = figure.add_subplot()
    for i, measure in enumerate(("difficulty", "tlx")):
        for j, name in enumerate(names):
            s = analysis.conditions[name][measure]
            if s.mean is None:
                continue
            scale = 1.0 if measure == "difficulty" else 7.0 / 100.0
            ax.bar(
                i + j * width, s.mean * scale, width, yerr=(s.sd or 0.0) * scale,
                color=colour[name], label=name if i == 0 else None, capsize=4,
            )  # fmt: skip
    ax.set_xticks([width / 2, 1 + width / 2], ["difficulty (1-7)", "raw TLX (scaled to 7)"])
    ax.set_ylim(0, 7.5)
    ax.set_title(f"{analysis.study}: ratings (mean, sd)")
    if any(analysis.conditions[n]["difficulty"].mean is not None for n in names):
        ax.legend()
    figure.tight_layout()
    written.append(_save(figure, out_dir / "ratings.png"))

    figure = Figure(figsize=(6, 5))
    ax = figure.add_subplot()
    labelled: set[str] = set()
    for (participant, name), row in last.items():
        if not row.log:
            continue
        try:
            points, _ = flight_path(read_flight_log(data_dir / row.log))
        except (FlightLogError, OSError) as exc:
            log.warning("no flight path for %s/%s: %s", participant, name, exc)
            continue
        if len(points):
            label = None if name in labelled else name
            labelled.add(name)
            ax.plot(points[:, 1], points[:, 2], color=colour[name], alpha=0.6, label=label)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.set_title(f"{analysis.study}: flight paths by condition")
    if labelled:
        ax.legend()
    figure.tight_layout()
    written.append(_save(figure, out_dir / "flight_paths.png"))
    return written
