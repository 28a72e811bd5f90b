"""TRACKING on the real simulator: centring, strafing around the ball, the distance guard.

Each scenario takes off, selects the ball from its ground-truth box (as a user's box
would be drawn) and judges the outcome from ground truth, not from the tracker.
"""

from __future__ import annotations

import asyncio
import itertools
import math

import pytest
from closed_loop import azimuth_travelled_deg, errors, since

from sketchpilot.command import Command
from sketchpilot.control.autopilot import TOO_CLOSE_WARNING
from sketchpilot.control.collect import approach
from sketchpilot.control.headless import SimFlight
from sketchpilot.control.modes import Mode
from sketchpilot.events import NoticeCode
from sketchpilot.sketch import Pad

pytestmark = pytest.mark.slow


def test_the_ball_selected_off_centre_is_centred_within_3_s_without_oscillation() -> None:
    async def scenario() -> None:
        async with SimFlight() as sim:
            await sim.takeoff()
            # Turn right and climb a little, so that the ball sits left of and below
            # the centre of the image.
            sim.hold(Pad.YAW, Command(yaw_rate=-0.3))
            sim.hold(Pad.ALTITUDE, Command(vz=0.4))
            await sim.wait(0.6)
            sim.release_all()
            await sim.wait(1.0)
            sim.select("ball")
            start_s = sim.now_s()
            await sim.wait(4.5)
            points = since(sim, start_s)
            first_x, first_y = errors(points[0])
            assert first_x < -0.25 and first_y > 0.02  # left of and below the centre
            settled = [p for p in points if p.time_s >= start_s + 3.0]
            assert settled and all(p.mode is Mode.TRACKING for p in points)
            for p in settled:
                ex, ey = errors(p)
                assert abs(ex) < 0.05 and abs(ey) < 0.05
            # It turned towards the ball (left, positive yaw rate) and never away from
            # it: no overshoot past the centre and no swinging back.
            xs = [errors(p)[0] for p in points]
            assert max(xs) < 0.02
            assert all(b >= a - 0.01 for a, b in itertools.pairwise(xs))
            assert points[1].command[3] > 0
            assert sim.crashes == 0

    asyncio.run(scenario())


def test_strafing_right_while_tracking_keeps_the_ball_centred_and_circles_it() -> None:
    async def scenario() -> None:
        async with SimFlight() as sim:
            await sim.takeoff()
            sim.select("ball")
            await sim.wait(1.0)
            await approach(sim, "ball", 2.0)
            assert sim.object_truth("ball").distance_m < 2.3
            start_s = sim.now_s()
            sim.hold(Pad.TRANSLATE, Command(roll=-0.2))  # strafe right
            await sim.wait(10.0)
            sim.release_all()
            points = since(sim, start_s)
            assert all(p.mode is Mode.TRACKING for p in points)
            worst = max(abs(errors(p)[0]) for p in points)
            assert worst < 0.08
            # The path curves round the ball: the drone goes a good way round it
            # (counter-clockwise seen from above when strafing right) and its heading
            # turns with it, while its distance changes little.
            travelled = azimuth_travelled_deg(points, (2.5, 0.6))
            assert travelled > 45.0
            turned = math.degrees(points[-1].yaw_rad - points[0].yaw_rad)
            assert turned == pytest.approx(travelled, abs=15.0)
            distances = [p.target_distance_m for p in points if p.target_distance_m]
            assert max(distances) - min(distances) < 0.8
            assert sim.crashes == 0

    asyncio.run(scenario())


def test_pushing_forward_towards_the_ball_stops_short_of_it_and_warns() -> None:
    async def scenario() -> None:
        async with SimFlight() as sim:
            await sim.takeoff()
            sim.select("ball")
            await sim.wait(1.0)
            start_s = sim.now_s()
            sim.hold(Pad.TRANSLATE, Command(pitch=0.6))  # the pilot keeps pushing
            seen = []  # what the page would show while the guard holds the drone back
            for _ in range(90):
                await sim.wait(0.1)
                decision = sim.flight.last_decision
                if decision is not None and decision.too_close:
                    seen.append((sim.flight.status().warnings, sim.flight.pilot_axes()))
            points = since(sim, start_s)
            distances = [p.target_distance_m for p in points if p.target_distance_m]
            assert min(distances) > 0.6
            # It did get close: the guard stopped it, it did not simply fly slowly.
            assert min(distances) < 1.6
            assert seen
            assert all(TOO_CLOSE_WARNING in warnings for warnings, _ in seen)
            assert all("pitch" not in axes for _, axes in seen)
            assert any(e.code is NoticeCode.TOO_CLOSE for e in sim.flight.events)
            assert sim.crashes == 0

    asyncio.run(scenario())
