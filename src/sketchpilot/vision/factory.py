"""`make_tracker`: the trackers by name, as the command line and the server offer them."""

from __future__ import annotations

import numpy as np

from sketchpilot.vision.default import DefaultParams, DefaultTracker
from sketchpilot.vision.mosse import MosseParams, MosseTracker
from sketchpilot.vision.tracker import Tracker

TRACKER_KINDS = ("default", "paper")


def make_tracker(kind: str, rng: np.random.Generator) -> Tracker:
    """A new tracker with its default parameters.

    kind: "default" (MOSSE with a padded window, scale estimation, a failure check and
        re-acquisition) or "paper" (MOSSE as Bolme et al. 2010 describe it).
    rng: the random numbers for the first filter's training warps.

    Raises:
        ValueError: an unknown kind, or rng is not a numpy Generator.
    """
    if kind == "default":
        return DefaultTracker(DefaultParams(), rng)
    if kind == "paper":
        return MosseTracker(MosseParams(), rng)
    raise ValueError(f"unknown tracker {kind!r}; choose one of {', '.join(TRACKER_KINDS)}")
