"""A scripted collection flight on the simulator: what `sketchpilot collect` flies.

Take off, turn until the object is in view, select it from the simulator's ground truth
(as a user's box would be drawn), approach it, collect while orbiting it (or hovering),
land, and sum up what the collection holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from sketchpilot.command import Command
from sketchpilot.control.autopilot import OrbitDirection, OrbitPlan
from sketchpilot.control.headless import SimFlight
from sketchpilot.control.modes import Mode
from sketchpilot.dataset.stats import collection_stats
from sketchpilot.dataset.store import read_collection
from sketchpilot.errors import CommandRejected
from sketchpilot.sketch import Pad


@dataclass(frozen=True, slots=True)
class CollectPlan:
    """A scripted collection flight (what `sketchpilot collect` flies).

    target: the simulator object's name. seconds: how long to collect, in (0, 3600].
    orbit: circle the target (else hover and track). speed_deg_s, direction, angle_deg:
    the orbit (an orbit that reaches its angle ends the collection; None: circle on).
    radius_m: approach the target to this distance before collecting, in [0.5, 5].
    name, label: the collection's folder name and the target's label.

    Raises:
        ValueError: a value out of its range.
    """

    target: str
    name: str
    label: str
    seconds: float = 60.0
    orbit: bool = True
    speed_deg_s: float = 10.0
    direction: OrbitDirection = OrbitDirection.RIGHT
    radius_m: float = 1.0
    angle_deg: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.seconds) and 0 < self.seconds <= 3600):
            raise ValueError(f"collect for 1 to 3600 seconds, not {self.seconds:g}")
        if not (math.isfinite(self.radius_m) and 0.5 <= self.radius_m <= 5.0):
            raise ValueError(f"the distance must be 0.5 to 5 m, not {self.radius_m:g}")
        OrbitPlan(self.speed_deg_s, self.direction, self.angle_deg)


@dataclass(frozen=True, slots=True)
class CollectReport:
    """What a collection flight achieved (`collection_stats` of what it wrote, and more)."""

    directory: Path
    images: int
    coverage: float
    covered_bins: int
    mean_psr: float | None
    crashes: int
    lost: int
    flown_s: float


async def find_target(sim: SimFlight, name: str, timeout_s: float = 12.0) -> None:
    """Turn on the spot until the named object is in view.

    Raises:
        CommandRejected: not found within timeout_s.
    """
    deadline_s = sim.now_s() + timeout_s
    while not _in_view(sim, name):
        if sim.now_s() > deadline_s:
            raise CommandRejected(f"the {name} did not come into view while turning round")
        sim.hold(Pad.YAW, Command(yaw_rate=0.3))
        await sim.wait(0.1)
    sim.release(Pad.YAW)
    await sim.wait(0.5)


def _in_view(sim: SimFlight, name: str) -> bool:
    obj = sim.object_truth(name)
    frame = sim.drone.last_frame
    if frame is None or obj.box_px is None or not obj.visible:
        return False
    box = obj.box_px.clipped(frame.width_px, frame.height_px)
    # Well inside the image, so that the box is the whole object.
    return (
        box is not None
        and box.area >= 0.95 * obj.box_px.area
        and 0.15 < box.cx / frame.width_px < 0.85
    )


async def approach(sim: SimFlight, name: str, distance_m: float, timeout_s: float = 30.0) -> None:
    """Fly forward while tracking until the object is within distance_m (or the guard stops
    the approach), then settle."""
    deadline_s = sim.now_s() + timeout_s
    while sim.object_truth(name).distance_m > distance_m and sim.now_s() < deadline_s:
        decision = sim.flight.last_decision
        if sim.flight.mode is not Mode.TRACKING or (decision is not None and decision.too_close):
            break
        remaining_m = sim.object_truth(name).distance_m - distance_m
        sim.hold(Pad.TRANSLATE, Command(pitch=min(0.4, 0.1 + 0.3 * remaining_m)))
        await sim.wait(0.1)
    if sim.release(Pad.TRANSLATE):
        await sim.wait(2.0)  # let it brake and the tracking settle


async def collect(sim: SimFlight, plan: CollectPlan) -> CollectReport:
    """Take off, select the target, approach it, collect (orbiting it), land.

    Raises:
        CommandRejected: the drone could not take off, or the target was not found.
        ValueError: the world has no such object.
        CollectionError: the collection could not be written.
    """
    sim.object_truth(plan.target)
    telemetry = sim.drone.last_telemetry
    if telemetry is None or not telemetry.state.airborne:
        await sim.takeoff()
    await find_target(sim, plan.target)
    sim.select(plan.target)
    await sim.wait(1.0)
    await approach(sim, plan.target, plan.radius_m)
    if sim.flight.mode is not Mode.TRACKING:
        raise CommandRejected(f"lost the {plan.target} while approaching it")
    sim.flight.start_collection(plan.name, plan.label)
    start_s = sim.now_s()
    if plan.orbit:
        # It has flown to the distance asked for: circle there, without a framing.
        orbit = OrbitPlan(plan.speed_deg_s, plan.direction, plan.angle_deg, frame=False)
        sim.flight.start_orbit(orbit, start_s)
    lost = 0
    was_lost = False
    while sim.now_s() - start_s < plan.seconds:
        await sim.wait(0.25)
        mode = sim.flight.mode_state.mode  # (not `.mode`: the check above narrowed it)
        is_lost = mode is Mode.LOST
        lost += is_lost and not was_lost
        was_lost = is_lost
        if plan.orbit and mode is Mode.TRACKING:
            break  # the orbit went all the way round
        if mode is Mode.MANUAL:
            break  # the target was lost for good: nothing more to collect
    flown_s = sim.now_s() - start_s
    sim.flight.stop_orbit(sim.now_s())
    await sim.flight.flush()
    sim.flight.stop_collection()
    await sim.land()
    directory = sim.data_dir / plan.name if sim.data_dir is not None else Path(plan.name)
    stats = collection_stats(read_collection(directory).samples)
    return CollectReport(
        directory=directory,
        images=stats.images,
        coverage=stats.coverage,
        covered_bins=stats.covered_bins,
        mean_psr=stats.mean_psr,
        crashes=sim.crashes,
        lost=lost,
        flown_s=flown_s,
    )
