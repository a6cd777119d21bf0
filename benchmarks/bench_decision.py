"""Decision time and memory of the planners (DISOMP and DISOMP+ unless told).

Prints, for the 1000 x 1000 paper grid and each planner: the median and p99 time of one
UAV's decision in a 2-UAV, 1000-step paper run and the run's wall time; then how decision
time and the planner's memory grow with 2, 8, 10 and 50 UAVs and with a 2000 x 2000 grid.
Run: python benchmarks/bench_decision.py [--planners disomp,disomp+,front]
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import time
import tracemalloc

import numpy as np

from disomp_mav.kinematic import simulate
from disomp_mav.scenario import Area, UavStart, load_scenario


def _with_uavs(sc, n: int, cells: int):
    area = Area(width_m=cells * 20.0, height_m=cells * 20.0, cell_m=20.0)
    rng = np.random.default_rng(0)
    # spread the UAVs over the area on a jittered lattice, 1 km or more apart
    side = int(np.ceil(np.sqrt(n)))
    step = area.width_m / (side + 1)
    uavs = []
    for k in range(n):
        i, j = divmod(k, side)
        uavs.append(UavStart(k + 1, step * (j + 1) + rng.uniform(-100, 100), step * (i + 1) + rng.uniform(-100, 100)))
    scale = cells / 1000.0
    targets = tuple(dataclasses.replace(t, x_m=t.x_m * scale, y_m=t.y_m * scale) for t in sc.target)
    return dataclasses.replace(sc, name=f"{n}uav-{cells}", area=area, uav=tuple(uavs), target=targets)


def _measure(sc, planner: str, steps: int):
    """Decision times from a plain run; memory from a short second run under tracemalloc
    (which slows numpy calls several times, so it never times anything)."""
    s = simulate(sc, planner, steps, 0).summary
    tracemalloc.start()
    simulate(sc, planner, 5, 0)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return s, peak


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planners", default="disomp,disomp+")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}")
    sc = load_scenario("paper")
    for planner in args.planners.split(","):
        runs, walls = [], []
        for seed in range(3):
            t0 = time.perf_counter()
            runs.append(simulate(sc, planner, 1000, seed).summary["decision_ms"])
            walls.append(time.perf_counter() - t0)
        med = sorted(r["median"] for r in runs)[1]
        medians = ", ".join("%.3f" % r["median"] for r in runs)
        p99s = ", ".join("%.3f" % r["p99"] for r in runs)
        print(f"{planner}: paper, 2 UAVs, 1000 steps, seeds 0-2: decision medians {medians} ms, p99s {p99s} ms; "
              f"median of medians {med:.3f} ms (paper, MATLAB: 90 ms; target <= 1 ms); "
              f"run wall time {', '.join('%.2f' % w for w in walls)} s (target <= 3 s)")
    for planner in args.planners.split(","):
        print()
        print(f"{planner}:")
        print("| UAVs | grid | decision median (ms) | p99 (ms) | run memory peak (MiB) | per UAV (MiB) |")
        print("|---:|---:|---:|---:|---:|---:|")
        for n, cells, steps in ((2, 1000, 300), (8, 1000, 200), (10, 1000, 200), (50, 1000, 60), (2, 2000, 300), (10, 2000, 100), (50, 2000, 30)):
            s, peak = _measure(_with_uavs(sc, n, cells), planner, steps)
            mib = peak / 2**20
            print(f"| {n} | {cells} x {cells} | {s['decision_ms']['median']:.3f} | {s['decision_ms']['p99']:.3f} | {mib:.0f} | {mib / n:.1f} |")


if __name__ == "__main__":
    main()
