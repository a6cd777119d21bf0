"""Safety invariants over many runs: no UAV in a threat, no turn above phi_max, none outside
the area, no two closer than d_min.

    python benchmarks/sweep_invariants.py --seeds 20 --steps 1000            # built-ins and random-0..9
    python benchmarks/sweep_invariants.py --seeds 10 --steps 2000 --dense    # 2-4 UAVs in 4 km x 4 km
    ... --delay-steps 0                                                       # reports on time

Prints every run that breaks one, then the count and the closest pair seen.
"""

from __future__ import annotations

import argparse
import dataclasses
from concurrent.futures import ProcessPoolExecutor

from disomp_mav.planners import PLANNERS
from disomp_mav.kinematic import simulate
from disomp_mav.scenario import BUILTIN_NAMES, GENERATED_PREFIX, Area, UavStart, load_scenario
from disomp_mav.world.metrics import broken_invariants


def dense(n: int):
    """n UAVs (2 to 4) and no targets in a 4 km x 4 km area."""
    sc = load_scenario("paper")
    starts = [UavStart(1, 1000.0, 2000.0), UavStart(2, 3000.0, 2000.0), UavStart(3, 2000.0, 1000.0), UavStart(4, 2000.0, 3000.0)]
    return dataclasses.replace(sc, name=f"dense{n}", area=Area(width_m=4000.0, height_m=4000.0, cell_m=20.0),
                               uav=tuple(starts[:n]), target=())


def _one(job):
    name, planner, seed, steps, delay = job
    sc = dense(int(name[5:])) if name.startswith("dense") else load_scenario(name)
    if delay is not None:
        sc = dataclasses.replace(sc, comm=dataclasses.replace(sc.comm, delay_steps=delay))
    s = simulate(sc, planner, steps, seed).summary
    bad = broken_invariants(sc, s)
    return name, planner, seed, bad, s["min_separation_m"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--generated", type=int, default=10, help="how many of the random-N family to add (default 10)")
    ap.add_argument("--dense", action="store_true", help="the 4 km area with 2, 3 and 4 UAVs instead of the built-ins")
    ap.add_argument("--delay-steps", type=int, default=None, help="every scenario's report delay (default: its own)")
    args = ap.parse_args()
    names = (["dense2", "dense3", "dense4"] if args.dense
             else [*BUILTIN_NAMES, *(f"{GENERATED_PREFIX}{n}" for n in range(args.generated))])
    jobs = [(n, p, seed, args.steps, args.delay_steps) for n in names for p in PLANNERS for seed in range(args.seeds)]
    broken, closest = 0, float("inf")
    with ProcessPoolExecutor() as ex:
        for name, planner, seed, bad, sep in ex.map(_one, jobs):
            if bad:
                broken += 1
                print(f"{name} {planner} seed {seed}: {'; '.join(bad)}")
            if sep is not None:
                closest = min(closest, sep)
    print(f"{len(jobs)} runs of {args.steps} steps: {broken} broke an invariant; closest pair {closest:.1f} m")


if __name__ == "__main__":
    main()
