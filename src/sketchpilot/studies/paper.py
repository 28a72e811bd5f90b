"""The paper's own figures for its studies, to print beside simulated ones.

From Alabachi & Sukthankar, "Intelligently Assisting Human-Guided Quadcopter
Photography": Study 1 (Table 1, six children, per step: how many managed it), Study 2
(Table 3: targets reached; Figure 4: time, significantly faster with the interface),
Study 3 (Figure 5: images, significantly more with the interface) and the difficulty
ratings (Figure 2: the interface rated significantly easier, ten participants).
"""

from __future__ import annotations

PAPER: dict[str, dict[str, str]] = {
    "study1": {
        "participants": "6 (ages 12-16)",
        "strokes": "take off 6/6, navigation 4/6, reach the goal 3/6, landing 2/6",
        "strokes+box": "take off 6/6, navigation 4/6, reach the goal 4/6, landing 5/6",
    },
    "study2": {
        "participants": "10, none had flown a drone",
        "targets reached": "joystick 40%, interface 100%",
        "time": "interface faster on average (p < 0.05, paired one-tailed t-test); "
        "crashes and overtime counted as 180 s",
        "crashes": "none with the interface",
        "difficulty": "interface rated easier (p < 0.05)",
    },
    "study3": {
        "participants": "10",
        "images": "interface collected significantly more (p < 0.05) than AR.FreeFlight",
        "difficulty": "interface rated easier (p < 0.05)",
    },
}


def paper_table(study: str) -> dict[str, str]:
    """The paper's figures for a built-in study (empty for others)."""
    return dict(PAPER.get(study, {}))
