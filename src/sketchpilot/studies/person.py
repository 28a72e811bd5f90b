"""What a simulated participant perceives: late, and with a misjudged distance.

Both scripted pilots (the sketch interface's and the joystick novice's) look at the
page through the same eyes, so that the two conditions differ only in the interface:

- **Perceptual delay.** The person acts on what the page showed `delay_s` ago. The
  crossover model's effective time delay for compensatory tracking is 0.2-0.5 s
  (McRuer & Jex 1967, "A review of quasi-linear pilot models", IEEE Trans. HFE-8(3),
  the tau_e of their Table 2); each participant draws theirs from U(0.30, 0.45) s,
  the upper part of that range, since none of them had flown before.
- **Distance from a monocular camera.** The person judges how far an object is from
  the camera image alone. Egocentric distances seen through a display are
  underestimated: Renner, Velichkovsky & Helmert 2013 ("The perception of egocentric
  distances in virtual environments - a review", ACM Computing Surveys 46(2)) report
  estimates of about 74% of the true distance on average in virtual environments,
  against about 94% in the real world. Each participant gets a bias factor drawn from
  N(0.85, 0.10), between the two, clipped to [0.6, 1.1]; every judgement adds 10%
  noise, the order of the depth-threshold Weber fraction for familiar/relative size
  at these ranges (Cutting & Vishton 1995, "Perceiving layout and knowing distances").

None of these numbers was chosen by looking at the paper's results.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .cockpit import Cockpit, View


@dataclass(frozen=True, slots=True)
class Perception:
    """One participant's eyes (see the module docstring).

    Raises:
        ValueError: a parameter outside its range.
    """

    delay_s: float = 0.35
    distance_bias: float = 0.85
    distance_noise: float = 0.10

    def __post_init__(self) -> None:
        for name, low, high in (
            ("delay_s", 0.0, 2.0),
            ("distance_bias", 0.3, 2.0),
            ("distance_noise", 0.0, 1.0),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {value!r}")

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Perception:
        """A participant drawn from the published ranges (module docstring)."""
        return cls(
            delay_s=float(rng.uniform(0.30, 0.45)),
            distance_bias=float(np.clip(rng.normal(0.85, 0.10), 0.6, 1.1)),
        )

    @classmethod
    def ideal(cls) -> Perception:
        """No delay, no misjudgement: the scripted pilot of the system's own tests."""
        return cls(delay_s=0.0, distance_bias=1.0, distance_noise=0.0)


class Eyes:
    """A participant looking at the page: each turn returns what was on the page
    `delay_s` ago, and judges distances as `perception` says."""

    def __init__(self, perception: Perception, rng: np.random.Generator) -> None:
        self.perception = perception
        self._rng = rng
        self._seen: deque[View] = deque()

    async def look(self, cockpit: Cockpit) -> View:
        """End the turn, and see the page as it was `delay_s` ago."""
        self._seen.append(await cockpit.tick())
        delay_s = self.perception.delay_s
        while len(self._seen) > 1 and self._seen[-1].time_s - self._seen[1].time_s >= delay_s:
            self._seen.popleft()
        return self._seen[0]

    def distance_m(self, true_m: float) -> float:
        """How far the person thinks an object `true_m` from the camera is."""
        p = self.perception
        noise = p.distance_noise * float(self._rng.standard_normal()) if p.distance_noise else 0.0
        return max(0.05, true_m * p.distance_bias * (1.0 + noise))
