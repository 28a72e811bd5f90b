"""make_tracker: the trackers by name."""

from __future__ import annotations

import numpy as np
import pytest

from sketchpilot.vision.default import DefaultTracker
from sketchpilot.vision.factory import TRACKER_KINDS, make_tracker
from sketchpilot.vision.mosse import MosseTracker


def test_make_tracker_builds_each_kind_with_default_parameters() -> None:
    assert TRACKER_KINDS == ("default", "paper")
    assert isinstance(make_tracker("default", np.random.default_rng(0)), DefaultTracker)
    paper = make_tracker("paper", np.random.default_rng(0))
    assert isinstance(paper, MosseTracker)
    assert paper.params.learning_rate == 0.125


def test_make_tracker_rejects_an_unknown_kind_or_a_missing_generator() -> None:
    with pytest.raises(ValueError, match="unknown tracker 'csrt'"):
        make_tracker("csrt", np.random.default_rng(0))
    with pytest.raises(ValueError, match="Generator"):
        make_tracker("default", None)  # type: ignore[arg-type]
