"""Collection statistics: how many images, how confident, and how many views.

View coverage is the fraction of the 36 azimuth bins of 10 degrees around the object
that hold at least one image: where the drone stood, seen from above, from ground truth
in the simulator and from the drone's heading otherwise (`DatasetSample.view_azimuth_rad`).
The paper says its interface gave more diverse views (Study 3); this measures it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from .sample import DatasetSample

COVERAGE_BINS = 36


def azimuth_bin(azimuth_rad: float, n_bins: int = COVERAGE_BINS) -> int:
    """The bin, 0 to n_bins - 1, of an azimuth (bin 0 starts at 0 rad, counter-clockwise).

    Raises:
        ValueError: a non-finite azimuth or n_bins < 1.
    """
    if not math.isfinite(azimuth_rad):
        raise ValueError(f"azimuth must be finite, got {azimuth_rad}")
    if n_bins < 1:
        raise ValueError(f"n_bins must be >= 1, got {n_bins}")
    fraction = (azimuth_rad % (2 * math.pi)) / (2 * math.pi)
    return min(int(fraction * n_bins), n_bins - 1)


def view_coverage(azimuths_rad: Iterable[float], n_bins: int = COVERAGE_BINS) -> float:
    """The fraction, in [0, 1], of n_bins equal azimuth bins holding at least one azimuth."""
    bins = {azimuth_bin(a, n_bins) for a in azimuths_rad}
    return len(bins) / n_bins


@dataclass(frozen=True, slots=True)
class CollectionStats:
    """images: sample count. mean_psr: None when empty. coverage: in [0, 1] (see module).
    covered_bins: how many of the 36 bins hold an image. coverage_source: "ground truth",
    "heading", "mixed" or "none". labels: the distinct labels, sorted."""

    images: int
    mean_psr: float | None
    coverage: float
    covered_bins: int
    coverage_source: str
    labels: tuple[str, ...]


def collection_stats(samples: Iterable[DatasetSample]) -> CollectionStats:
    items = list(samples)
    azimuths = [a for a in (s.view_azimuth_rad for s in items) if a is not None]
    from_truth = {s.view_from_truth for s in items if s.view_azimuth_rad is not None}
    source = (
        "none"
        if not from_truth
        else "mixed"
        if len(from_truth) == 2
        else "ground truth"
        if True in from_truth
        else "heading"
    )
    covered = len({azimuth_bin(a) for a in azimuths})
    return CollectionStats(
        images=len(items),
        mean_psr=sum(s.psr for s in items) / len(items) if items else None,
        coverage=covered / COVERAGE_BINS,
        covered_bins=covered,
        coverage_source=source,
        labels=tuple(sorted({s.label for s in items})),
    )


@dataclass(frozen=True, slots=True)
class RegistrationStats:
    """How much of a collection its 3D model used: registered photos of `images`, the
    azimuth bins holding a registered photo (beside `CollectionStats.covered_bins`), and
    the sample indices that did not register (the views to take again)."""

    registered: int
    images: int
    covered_bins: int
    missing: tuple[int, ...]


def registration_stats(
    samples: Iterable[DatasetSample], registered: Mapping[int, bool]
) -> RegistrationStats:
    """`registered`: sample index -> registered (a reconstruction's report.json); a sample
    it does not list (added after the reconstruction) counts as not registered."""
    items = list(samples)
    done = [s for s in items if registered.get(s.index, False)]
    azimuths = [a for a in (s.view_azimuth_rad for s in done) if a is not None]
    return RegistrationStats(
        registered=len(done),
        images=len(items),
        covered_bins=len({azimuth_bin(a) for a in azimuths}),
        missing=tuple(s.index for s in items if not registered.get(s.index, False)),
    )
