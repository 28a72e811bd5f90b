"""How much faster than real time a study runs, and what --quick buys.

Runs study 2 with the sketch pilot (the whole stack: stepped simulator, server, pilot
over the WebSocket, flight log, report) with the drone's camera (640 x 360 at 30 fps)
and with --quick's (320 x 180 at 15 fps), interleaved, in this process. For each it
prints the simulated seconds flown (take-off to landing, from the run's log), the wall
and CPU seconds the run took (this process and the simulator's), and the speed-up over
real time; then the ratios of the two. Both must reach every target.

    python bench/studies.py [--repeat N] [--study study2]
"""

from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
import time
from pathlib import Path

from sketchpilot.log.reader import read_flight_log
from sketchpilot.log.report import flight_metrics
from sketchpilot.studies.cli import quick_config
from sketchpilot.studies.runner import run_study_sync
from sketchpilot.studies.study import load_study


def cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="runs per camera (default 1)")
    parser.add_argument("--study", default="study2")
    args = parser.parse_args()
    study = load_study(args.study)
    results: dict[str, list[tuple[float, float, float]]] = {"full": [], "quick": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for name in ("full", "quick"):
                config = quick_config() if name == "quick" else None
                wall0, cpu0 = time.monotonic(), cpu_s()
                result = run_study_sync(
                    study, "sketch", seed=0, data_dir=Path(tmp) / f"{name}{i}", sim_config=config
                )
                wall, cpu = time.monotonic() - wall0, cpu_s() - cpu0
                assert result.log is not None
                flown = flight_metrics(
                    read_flight_log(result.log)
                ).duration_s  # take-off to landing
                results[name].append((flown, wall, cpu))
                print(
                    f"{name:5s} run {i}: {result.targets_reached}/{result.targets_total} targets, "
                    f"{result.crashes} crashes, {result.duration_s:.1f} s task, "
                    f"{result.images} images"
                )
    print(f"{'camera':8s} {'sim s':>7s} {'wall s':>7s} {'cpu s':>7s} {'x real time':>12s}")
    medians = {}
    for name, rows in results.items():
        flown = statistics.median(r[0] for r in rows)
        wall = statistics.median(r[1] for r in rows)
        cpu = statistics.median(r[2] for r in rows)
        medians[name] = (wall, cpu)
        print(f"{name:8s} {flown:7.1f} {wall:7.1f} {cpu:7.1f} {flown / wall:12.2f}")
    print(
        f"quick / full: wall {medians['quick'][0] / medians['full'][0]:.2f}, "
        f"cpu {medians['quick'][1] / medians['full'][1]:.2f}"
    )


if __name__ == "__main__":
    main()
