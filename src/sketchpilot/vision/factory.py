"""`make_tracker`: the trackers by name, as the command line and the server offer them."""

from __future__ import annotations

import numpy as np

from sketchpilot.errors import UsageError
from sketchpilot.vision.default import DefaultParams, DefaultTracker
from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.mosse import MosseParams, MosseTracker
from sketchpilot.vision.siamese import model_paths, network, runtime_available
from sketchpilot.vision.tracker import Tracker

TRACKER_KINDS = ("default", "learned", "filter", "paper")

# The kinds, for --help texts.
TRACKER_HELP = (
    "default: the learned tracker. learned: a small learned network (NanoTrack v2, "
    "shipped with sketchpilot) checked by a correlation filter, which holds people and "
    "vehicles in real drone video far better than the filter and says ok almost only on "
    "the target (the network on one frame in three at least, the filter alone between: "
    "0.2-3 ms a frame). filter: the improved correlation filter alone (the default "
    "before the learned tracker; about the same CPU time). paper: MOSSE "
    "as published (Bolme et al. 2010)"
)


def tracker_name(kind: str) -> str:
    """The tracker a kind builds, by the name that stays ("default" is "learned"), as
    flight logs record it: a log from before the learned default said "default" for
    the filter."""
    return "learned" if kind == "default" else kind


# The kinds that run the learned network (a few milliseconds a frame).
NETWORK_KINDS = tuple(kind for kind in TRACKER_KINDS if tracker_name(kind) == "learned")


def check_tracker(kind: str, option: str = "--tracker") -> None:
    """Refuse, before anything starts, a tracker that cannot run here.

    Raises:
        UsageError: an unknown kind, or the learned tracker without ONNX Runtime or its
            model files.
    """
    try:
        make_tracker(kind, np.random.default_rng(0))
    except ValueError as exc:
        raise UsageError(f"{option} {kind}: {exc}") from None


def make_tracker(kind: str, rng: np.random.Generator) -> Tracker:
    """A new tracker with its default parameters.

    kind: "default" or "learned" (NanoTrack v2 with a checking filter:
        `sketchpilot.vision.learned`), "filter" (MOSSE with a padded window, scale
        estimation, a failure check and re-acquisition: `sketchpilot.vision.default`)
        or "paper" (MOSSE as Bolme et al. 2010 describe it).
    rng: the random numbers for the first filter's training warps.

    Raises:
        ValueError: an unknown kind, rng is not a numpy Generator, or "default" or
            "learned" on an installation without ONNX Runtime or whose model files
            are missing or will not load.
    """
    name = tracker_name(kind)
    if name == "filter":
        return DefaultTracker(DefaultParams(), rng)
    if name == "paper":
        return MosseTracker(MosseParams(), rng)
    if name == "learned":
        if not runtime_available():
            raise ValueError(
                "the learned tracker needs ONNX Runtime (the onnxruntime package), which "
                "this installation lacks: reinstall sketchpilot, or use --tracker filter"
            )
        try:
            model_paths()
        except FileNotFoundError as exc:
            raise ValueError(str(exc)) from None
        try:
            # Loaded here, once a process, so that a damaged file is refused before
            # anything starts and the first selection does not wait for the load.
            network()
        except Exception as exc:  # ONNX Runtime and OpenCV raise their own kinds
            reason = " ".join(str(exc).split())  # OpenCV's run over several lines
            raise ValueError(
                f"the learned tracker's network would not load ({reason}): reinstall "
                "sketchpilot, or use --tracker filter"
            ) from None
        return LearnedTracker(LearnedParams(), rng)
    raise ValueError(f"unknown tracker {kind!r}; choose one of {', '.join(TRACKER_KINDS)}")
