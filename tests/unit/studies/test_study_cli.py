"""The study command's input checks, the comparison table, and the pilots' parts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sketchpilot.cli import main
from sketchpilot.clock import FakeClock
from sketchpilot.geometry import BoxPx
from sketchpilot.studies.cli import format_table, summarise
from sketchpilot.studies.cockpit import Cockpit, View
from sketchpilot.studies.novice import OperatorParams
from sketchpilot.studies.person import Perception
from sketchpilot.studies.pilots import make_pilot
from sketchpilot.studies.runner import StudyResult, TargetTime, run_study_sync
from sketchpilot.studies.study import load_study, parse_study


def result(pilot: str, reached: list[float | None], crashes: int, images: int) -> StudyResult:
    done = bool(reached) and all(r is not None for r in reached)
    return StudyResult(
        study="study2",
        pilot=pilot,
        seed=0,
        condition="sui" if pilot == "sketch" else "joystick",
        targets=tuple(TargetTime(f"t{i}", r) for i, r in enumerate(reached)),
        crashes=crashes,
        duration_s=max(r for r in reached if r is not None) if done else 180.0,
        images=images,
        coverage=0.5 if images else 0.0,
        distance_m=10.0,
        completed=done,
        end="done" if done else "time limit",
        log=None,
        report=None,
    )


def test_the_summary_counts_unfinished_runs_at_the_time_limit_as_the_paper_did() -> None:
    study = load_study("study2")
    runs = [
        result("joystick", [10.0, 20.0, 30.0], 0, 0),
        result("joystick", [12.0, None, None], 1, 0),
    ]
    row = summarise(study, runs)
    assert row["targets_reached_pct"] == pytest.approx(100 * 4 / 6)
    assert row["mean_time_s"] == pytest.approx((30.0 + 180.0) / 2)
    assert row["completed"] == 1 and row["crashes"] == 1
    table = format_table({"sketch": summarise(study, [result("sketch", [5.0, 9.0, 20.0], 0, 3)]),
                          "joystick": row})  # fmt: skip
    lines = table.splitlines()
    assert lines[0].split()[:3] == ["condition", "targets", "reached"]
    assert lines[1].split()[:3] == ["sketch", "100%", "20.0"]
    assert lines[2].split()[:3] == ["joystick", "67%", "105.0"]


def test_a_study_without_targets_has_no_target_percentage() -> None:
    row = summarise(load_study("study3"), [result("sketch", [], 0, 80)])
    assert row["targets_reached_pct"] is None and row["mean_images"] == 80
    assert row["completed"] is None
    assert format_table({"sketch": row}).splitlines()[1].split().count("-") == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["study"], "say what to do"),
        (["study", "run", "study9", "--pilot", "sketch"], "no study 'study9'"),
        (["study", "run", "study2", "--pilot", "sketch", "--seed", "-1"], "--seed"),
        (["study", "compare", "study2", "--runs", "0"], "--runs"),
    ],
)
def test_bad_study_commands_exit_2_with_one_line(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main([*args, "--data", str(tmp_path)] if len(args) > 1 else args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_an_unknown_pilot_is_refused_by_the_command_line(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["study", "run", "study2", "--pilot", "autopilot"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_runs_refuse_bad_pilots_seeds_and_objects_before_starting(tmp_path: Path) -> None:
    study = load_study("study2")
    with pytest.raises(ValueError, match="unknown pilot"):
        run_study_sync(study, "robot", data_dir=tmp_path)
    with pytest.raises(ValueError, match="seed"):
        run_study_sync(study, "sketch", seed=-3, data_dir=tmp_path)
    elsewhere = parse_study(
        {"name": "x", "time_limit_s": 10, "targets": [{"kind": "face", "object": "piano"}]}
    )
    with pytest.raises(ValueError, match="piano"):
        run_study_sync(elsewhere, "sketch", data_dir=tmp_path)
    assert not any(tmp_path.iterdir())


def test_simulated_people_refuse_impossible_reflexes_and_vary_by_seed() -> None:
    with pytest.raises(ValueError, match="delay_s"):
        Perception(delay_s=-0.1)
    with pytest.raises(ValueError, match="distance_bias"):
        Perception(distance_bias=float("nan"))
    with pytest.raises(ValueError, match="crossover"):
        OperatorParams(crossover_rad_s=0.0)
    people = [Perception.draw(np.random.default_rng(seed)) for seed in range(20)]
    assert all(0.30 <= p.delay_s <= 0.45 and 0.6 <= p.distance_bias <= 1.1 for p in people)
    assert len({p.delay_s for p in people}) == 20
    # Hick-Hyman: 0.2 s + 0.15 s/bit * log2(4 + 1) to choose among four axes.
    assert OperatorParams().switch_s == pytest.approx(0.2 + 0.15 * 2.321928, abs=1e-5)
    assert make_pilot("joystick", 4).name == "joystick"
    assert make_pilot("sketch", 4).name == "sketch"


def test_the_cockpit_needs_a_page_link_and_a_human_pace() -> None:
    clock = FakeClock()
    with pytest.raises(ValueError, match="link"):
        Cockpit("ftp://127.0.0.1:1/", clock, lambda: None)
    with pytest.raises(ValueError, match="period"):
        Cockpit("http://127.0.0.1:1/?token=x", clock, lambda: None, period_s=0.0)


def test_the_view_measures_offsets_from_the_image_centre() -> None:
    view = View(0.0, {"sim_pose": {"x_m": 1, "y_m": 2, "z_m": 1, "yaw_rad": 0.5}}, None, 640, 360)
    assert view.offset(BoxPx.from_center(480, 90, 20, 20)) == (0.25, -0.25)
    assert view.pose == (1, 2, 1, 0.5)
    assert view.seen("ball") is None and view.images == 0 and view.mode == "MANUAL"
