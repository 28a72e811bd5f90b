"""A study's results analysed as the paper did (`sketchpilot study analyze`).

Per condition: targets reached (% of all targets, across participants, as the paper's
Table 3), time (a crash or overtime counted as the time limit, as the paper's Figure
4), crashes, images collected, view coverage, and the ratings (the 7-point difficulty
and the raw NASA-TLX), each with its mean and standard deviation (n - 1). Between the
treatment condition and the other one: a paired, one-tailed t-test per measure
(scipy.stats.ttest_rel), over the participants who flew both, in the direction the
paper hypothesised (the interface is faster, reaches more targets, crashes less,
collects more and is rated easier).

The treatment is the condition that allows the selection (the SUI, or Study 1's
strokes + box); where both or neither do, the study's first condition.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import Any

from scipy import stats

from .results import ResultRow
from .study import Study


@dataclass(frozen=True, slots=True)
class Measure:
    """A column analysed: its name, how to read it from a row, and which way is better."""

    name: str
    title: str
    higher_is_better: bool


MEASURES = (
    Measure("targets_reached_pct", "targets reached (%)", True),
    Measure("time_s", "time (s)", False),
    Measure("crashes", "crashes", False),
    Measure("images", "images collected", True),
    Measure("coverage", "view coverage", True),
    Measure("difficulty", "difficulty (1-7)", False),
    Measure("tlx", "raw NASA-TLX (0-100)", False),
)


def _value(row: ResultRow, measure: str) -> float | None:
    value = getattr(row, measure)
    return None if value is None else float(value)


@dataclass(frozen=True, slots=True)
class Summary:
    n: int
    mean: float | None
    sd: float | None

    def to_json(self) -> dict[str, Any]:
        return {"n": self.n, "mean": self.mean, "sd": self.sd}


def summarise(values: list[float]) -> Summary:
    """Mean and sample standard deviation (None where there are too few values)."""
    if not values:
        return Summary(0, None, None)
    sd = statistics.stdev(values) if len(values) > 1 else None
    return Summary(len(values), statistics.fmean(values), sd)


@dataclass(frozen=True, slots=True)
class PairedTest:
    """A paired one-tailed t-test of treatment against control on one measure.

    alternative: "greater" or "less" (treatment minus control). p and t are None when
    the test cannot be made (fewer than two pairs, or no variation in the
    differences), and `why` says so.
    """

    measure: str
    pairs: int
    alternative: str
    t: float | None
    p: float | None
    why: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "measure": self.measure,
            "pairs": self.pairs,
            "alternative": self.alternative,
            "t": self.t,
            "p": self.p,
            "why": self.why,
        }


def paired_test(measure: Measure, treatment: list[float], control: list[float]) -> PairedTest:
    """Student's paired t-test, one-tailed in the measure's better direction."""
    alternative = "greater" if measure.higher_is_better else "less"
    n = len(treatment)
    if n < 2:
        return PairedTest(measure.name, n, alternative, None, None, "fewer than two pairs")
    differences = [a - b for a, b in zip(treatment, control, strict=True)]
    if max(differences) == min(differences):
        return PairedTest(measure.name, n, alternative, None, None, "no variation in the pairs")
    result = stats.ttest_rel(treatment, control, alternative=alternative)
    return PairedTest(measure.name, n, alternative, float(result.statistic), float(result.pvalue))


def treatment_of(study: Study) -> tuple[str, str]:
    """(treatment, control) condition names (module docstring). Raises ValueError for a
    study without two conditions."""
    if len(study.conditions) < 2:
        raise ValueError(f"study {study.name!r} has one condition: nothing to compare")
    selecting = [c.name for c in study.conditions if c.selection]
    treatment = selecting[0] if len(selecting) == 1 else study.conditions[0].name
    control = next(c.name for c in study.conditions if c.name != treatment)
    return treatment, control


@dataclass(frozen=True, slots=True)
class Analysis:
    study: str
    treatment: str
    control: str
    participants: int
    conditions: dict[str, dict[str, Summary]]
    targets_reached_pct: dict[str, float | None]
    tests: tuple[PairedTest, ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "study": self.study,
            "treatment": self.treatment,
            "control": self.control,
            "participants": self.participants,
            "targets_reached_pct": self.targets_reached_pct,
            "conditions": {
                c: {m: s.to_json() for m, s in per.items()} for c, per in self.conditions.items()
            },
            "tests": [t.to_json() for t in self.tests],
        }


def analyze(study: Study, rows: list[ResultRow]) -> Analysis:
    """The analysis of a study's rows (see the module docstring).

    A participant's repeated run of a condition counts once: the last row recorded.

    Raises:
        ValueError: the study has fewer than two conditions.
    """
    treatment, control = treatment_of(study)
    last: dict[tuple[str, str], ResultRow] = {}
    for row in rows:
        if row.study == study.name:
            last[(row.participant, row.condition)] = row
    by_condition: dict[str, list[ResultRow]] = {c.name: [] for c in study.conditions}
    for (_, condition), row in last.items():
        by_condition.setdefault(condition, []).append(row)
    conditions = {}
    overall: dict[str, float | None] = {}
    for name, cond_rows in by_condition.items():
        conditions[name] = {
            m.name: summarise([v for r in cond_rows if (v := _value(r, m.name)) is not None])
            for m in MEASURES
        }
        total = sum(r.targets_total for r in cond_rows)
        overall[name] = 100.0 * sum(r.targets_reached for r in cond_rows) / total if total else None
    both = sorted({p for p, c in last if c == treatment} & {p for p, c in last if c == control})
    tests = []
    for measure in MEASURES:
        pairs = [
            (_value(last[(p, treatment)], measure.name), _value(last[(p, control)], measure.name))
            for p in both
        ]
        kept = [(a, b) for a, b in pairs if a is not None and b is not None]
        treated = [a for a, _ in kept if a is not None]
        controls = [b for _, b in kept if b is not None]
        tests.append(paired_test(measure, treated, controls))
    return Analysis(
        study.name,
        treatment,
        control,
        len({p for p, _ in last}),
        conditions,
        overall,
        tuple(tests),
    )


def format_analysis(analysis: Analysis) -> str:
    """The analysis as a plain-text table for the terminal."""
    names = list(analysis.conditions)
    lines = [("measure", *(f"{n} mean (sd)" for n in names), "paired one-tailed t-test")]
    for measure in MEASURES:
        cells = []
        for name in names:
            s = analysis.conditions[name][measure.name]
            if s.mean is None:
                cells.append("-")
            else:
                sd = "" if s.sd is None else f" ({s.sd:.2f})"
                cells.append(f"{s.mean:.2f}{sd}")
        if all(c == "-" for c in cells):
            continue
        test = next(t for t in analysis.tests if t.measure == measure.name)
        if test.p is None:
            verdict = test.why or "-"
        else:
            verdict = f"t = {test.t:.2f}, p = {test.p:.3g} ({test.pairs} pairs)"
        lines.append((measure.title, *cells, verdict))
    pct = ", ".join(
        f"{n}: {'-' if v is None else f'{v:.0f}%'}" for n, v in analysis.targets_reached_pct.items()
    )
    widths = [max(len(line[i]) for line in lines) for i in range(len(lines[0]))]
    table = "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip() for line in lines
    )
    head = (
        f"{analysis.study}: {analysis.participants} participant(s); treatment "
        f"{analysis.treatment}, control {analysis.control}; targets reached overall: {pct}"
    )
    return f"{head}\n{table}"


def is_significant(test: PairedTest, alpha: float = 0.05) -> bool:
    return test.p is not None and math.isfinite(test.p) and test.p < alpha
