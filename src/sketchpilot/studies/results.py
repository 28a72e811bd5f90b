"""A study's results table: one CSV row per participant and condition.

`DATA/studies/NAME/results.csv` holds the participants' runs (`sketchpilot serve
--study NAME --participant ID`); `DATA/studies/NAME/simulated.csv` the simulated
participants of `sketchpilot study compare`. Each row is appended as one line,
flushed and fsync'd, so a crash loses at most the row being written; a torn last line
is skipped (and counted) when the file is read back. Any spreadsheet or
`csv.DictReader` reads the file.

Counterbalancing: the conditions' order for each participant comes from a balanced
Latin square (Williams 1949: every condition in every position, and after every other
condition, equally often). With two conditions, participants alternate A-B and B-A in
the order they first appear in the file.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from .study import Study, StudyError

STUDIES_DIR = "studies"
RESULTS_CSV = "results.csv"
SIMULATED_CSV = "simulated.csv"
# Raw NASA-TLX (Hart 2006, "NASA-Task Load Index (NASA-TLX); 20 years later"): six
# subscales rated 0-100, averaged without the pairwise weights.
TLX_SCALES = ("mental", "physical", "temporal", "performance", "effort", "frustration")
# The paper's difficulty rating: 1 = easiest to use, 7 = most difficult.
DIFFICULTY_RANGE = (1, 7)


@dataclass(frozen=True, slots=True)
class ResultRow:
    """One participant's run in one condition.

    time_s: the time to complete the task, counted as the time limit when it was not
    completed (a crash or overtime), as the paper does. position: 1 for the
    participant's first condition. difficulty: the 7-point rating (None: not asked
    yet). tlx_*: raw NASA-TLX subscales, 0-100 (None: not asked).
    """

    study: str
    participant: str
    condition: str
    position: int
    pilot: str
    seed: int | None
    targets_total: int
    targets_reached: int
    completed: bool
    time_s: float
    crashes: int
    images: int
    coverage: float
    difficulty: int | None = None
    tlx_mental: float | None = None
    tlx_physical: float | None = None
    tlx_temporal: float | None = None
    tlx_performance: float | None = None
    tlx_effort: float | None = None
    tlx_frustration: float | None = None
    log: str = ""
    recorded_utc: str = ""

    def __post_init__(self) -> None:
        check_participant(self.participant)
        if self.position < 1:
            raise ValueError(f"position must be 1 or more, got {self.position}")
        if not 0 <= self.targets_reached <= self.targets_total:
            raise ValueError("targets_reached must be between 0 and targets_total")
        for name in ("time_s", "coverage"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")
        if self.difficulty is not None:
            check_difficulty(self.difficulty)
        for scale in TLX_SCALES:
            value = getattr(self, f"tlx_{scale}")
            if value is not None and not (math.isfinite(value) and 0 <= value <= 100):
                raise ValueError(f"NASA-TLX {scale} must be 0-100, got {value!r}")

    @property
    def targets_reached_pct(self) -> float | None:
        if not self.targets_total:
            return None
        return 100.0 * self.targets_reached / self.targets_total

    @property
    def tlx(self) -> float | None:
        """The raw TLX score: the mean of the six subscales (None unless all rated)."""
        values: list[float | None] = [getattr(self, f"tlx_{s}") for s in TLX_SCALES]
        rated = [v for v in values if v is not None]
        return sum(rated) / len(rated) if len(rated) == len(values) else None


def check_participant(participant: str) -> str:
    """A participant ID: 1-32 letters, digits, - or _ (it names folders). Raises ValueError."""
    ok = 0 < len(participant) <= 32 and participant.replace("-", "").replace("_", "").isalnum()
    if not ok or not participant.isascii():
        raise ValueError(f"a participant ID is 1-32 letters, digits, - or _, got {participant!r}")
    return participant


def check_difficulty(value: object) -> int:
    """A 7-point rating. Raises ValueError."""
    low, high = DIFFICULTY_RANGE
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(
            f"the difficulty rating must be a whole number {low}-{high}, not {value!r}"
        )
    return value


_COLUMNS = tuple(f.name for f in fields(ResultRow))
_INTS = {"position", "seed", "targets_total", "targets_reached", "crashes", "images", "difficulty"}
_FLOATS = {"time_s", "coverage", *(f"tlx_{s}" for s in TLX_SCALES)}


def _encode(row: ResultRow) -> str:
    out = io.StringIO()
    values = {k: ("" if v is None else v) for k, v in asdict(row).items()}
    csv.DictWriter(out, _COLUMNS, lineterminator="\n").writerow(values)
    return out.getvalue()


def _decode(raw: dict[str, str]) -> ResultRow:
    values: dict[str, object] = {}
    for name in _COLUMNS:
        text = raw.get(name)
        if text is None:
            raise ValueError(f"missing column {name!r}")
        if name in _INTS:
            values[name] = None if text == "" else int(text)
        elif name in _FLOATS:
            values[name] = None if text == "" else float(text)
        elif name == "completed":
            values[name] = text == "True"
        else:
            values[name] = text
    return ResultRow(**values)  # type: ignore[arg-type]


class ResultsFile:
    """The CSV of one study's results (see the module docstring)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.skipped = 0  # rows that could not be read back (a torn last line)

    @classmethod
    def of(cls, data_dir: Path, study: str, *, simulated: bool = False) -> ResultsFile:
        name = SIMULATED_CSV if simulated else RESULTS_CSV
        return cls(data_dir / STUDIES_DIR / study / name)

    def append(self, row: ResultRow) -> None:
        """Add one row, durably.

        Raises:
            OSError: the disk is full or the folder cannot be written (nothing is lost
                of the rows already there).
        """
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.exists() or self.path.stat().st_size == 0
        text = (",".join(_COLUMNS) + "\n" if new else "") + _encode(row)
        with open(self.path, "a", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())

    def replace_all(self, rows: list[ResultRow]) -> None:
        """Write the whole table anew (a temporary file renamed into place)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        temp = self.path.with_name(f".{self.path.name}.tmp")
        with open(temp, "w", encoding="utf-8", newline="") as f:
            f.write(",".join(_COLUMNS) + "\n" + "".join(_encode(r) for r in rows))
            f.flush()
            os.fsync(f.fileno())
        os.replace(temp, self.path)

    def read(self) -> list[ResultRow]:
        """Every readable row, in file order (an absent file: none)."""
        self.skipped = 0
        if not self.path.exists():
            return []
        rows = []
        with open(self.path, encoding="utf-8", newline="") as f:
            for raw in csv.DictReader(f):
                try:
                    rows.append(_decode(raw))
                except (ValueError, TypeError):
                    self.skipped += 1
        return rows

    def participants(self) -> list[str]:
        """The participants in the order they first appear."""
        return list(dict.fromkeys(r.participant for r in self.read()))


def latin_square(n: int) -> list[list[int]]:
    """A balanced Latin square of n conditions (Williams design): rows are orders.

    For even n, n rows; for odd n, the square and its mirror (2n rows), so that each
    condition follows each other equally often.
    """
    if n < 1:
        raise ValueError("a Latin square needs at least one condition")
    first = [0]
    low, high = 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[(c + i) % n for c in first] for i in range(n)]
    if n % 2:
        rows += [list(reversed(r)) for r in rows]
    return rows


def condition_order(study: Study, results: ResultsFile, participant: str) -> tuple[str, ...]:
    """The order of the study's conditions for `participant`: the next row of the
    balanced Latin square, by the order participants first appear in the results
    (so a returning participant keeps their order)."""
    check_participant(participant)
    known = results.participants()
    index = known.index(participant) if participant in known else len(known)
    square = latin_square(len(study.conditions))
    names = [c.name for c in study.conditions]
    return tuple(names[i] for i in square[index % len(square)])


def next_condition(study: Study, results: ResultsFile, participant: str) -> tuple[str, int]:
    """The condition `participant` flies next and its position (1-based).

    Raises:
        StudyError: the participant has flown every condition already.
    """
    order = condition_order(study, results, participant)
    done = {r.condition for r in results.read() if r.participant == participant}
    for position, name in enumerate(order, start=1):
        if name not in done:
            return name, position
    raise StudyError(f"participant {participant!r} has flown every condition of {study.name!r}")
