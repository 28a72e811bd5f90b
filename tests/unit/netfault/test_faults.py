"""The fault model alone: seeded, so every figure below is exact for its seed."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sketchpilot.netfault import Blackout, FaultModel, FaultProfile, LinkFaults


def model(seed: int = 1, **profile: float) -> FaultModel:
    return FaultModel(FaultProfile(**profile), np.random.default_rng(seed))


def test_a_clean_link_delivers_every_datagram_at_once() -> None:
    m = model()
    assert [m.plan(t * 0.01) for t in range(5)] == [(t * 0.01,) for t in range(5)]
    assert m.counts.delivered == 5 and m.counts.dropped == 0


def test_loss_drops_about_its_share_and_the_seed_replays_it() -> None:
    first = model(seed=7, loss=0.2)
    fates = [first.plan(i * 0.01) for i in range(5000)]
    share = sum(1 for f in fates if not f) / len(fates)
    assert 0.18 < share < 0.22
    again = model(seed=7, loss=0.2)
    assert [again.plan(i * 0.01) for i in range(5000)] == fates


def test_delay_and_jitter_stay_in_their_band_and_reorder_datagrams() -> None:
    m = model(delay_s=0.04, jitter_s=0.02)
    sent = [i * 0.005 for i in range(2000)]
    arrivals = [m.plan(t)[0] for t in sent]
    delays = [a - t for a, t in zip(arrivals, sent, strict=True)]
    assert min(delays) >= 0.02 - 1e-12 and max(delays) <= 0.06 + 1e-12
    assert abs(float(np.mean(delays)) - 0.04) < 0.002
    overtaken = sum(1 for a, b in itertools.pairwise(arrivals) if b < a)
    assert overtaken > 100  # 5 ms apart, +-20 ms of jitter: many overtake


def test_duplicates_arrive_twice_and_reordered_ones_late() -> None:
    m = model(delay_s=0.01, duplicate=1.0)
    assert m.plan(0.0) == (0.01, 0.011)
    late = model(delay_s=0.01, reorder=1.0)
    assert late.plan(0.0) == (pytest.approx(0.02),)


def test_a_blackout_silences_every_model_sharing_it_until_it_ends() -> None:
    blackout = Blackout()
    up = FaultModel(FaultProfile(), np.random.default_rng(0), blackout)
    down = FaultModel(FaultProfile(delay_s=0.1), np.random.default_rng(1), blackout)
    blackout.start(1.0, 3.0)
    assert up.plan(1.5) == () and down.plan(3.9) == ()
    assert up.plan(4.0) == (4.0,)
    assert up.counts.blacked_out == 1 and down.counts.blacked_out == 1
    # A TCP stream is held, not cut: its bytes go at the end, in order.
    assert down.plan_stream(2.0) == pytest.approx(4.1)
    assert down.plan_stream(2.5) == pytest.approx(4.1)


def test_tcp_chunks_keep_their_order_and_a_lost_one_only_comes_late() -> None:
    m = model(seed=3, loss=0.5, delay_s=0.05, jitter_s=0.05)
    times = [m.plan_stream(i * 0.001) for i in range(500)]
    assert times == sorted(times)
    assert m.counts.dropped > 0 and m.counts.delivered == 500


@pytest.mark.parametrize(
    "profile",
    [
        {"loss": 1.5},
        {"loss": -0.1},
        {"delay_s": -1.0},
        {"delay_s": float("nan")},
        {"delay_s": 0.01, "jitter_s": 0.02},
    ],
)
def test_impossible_profiles_are_refused(profile: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        FaultProfile(**profile)


def test_a_wifi_link_is_the_same_both_ways() -> None:
    link = LinkFaults.wifi(0.2, 0.04, 0.02)
    assert link.up == link.down == FaultProfile(loss=0.2, delay_s=0.04, jitter_s=0.02)
    with pytest.raises(ValueError):
        Blackout().start(0.0, -1.0)
