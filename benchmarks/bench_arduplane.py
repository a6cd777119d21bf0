"""The real ArduPlane SITL flying our airframe, beside our own autopilot and the kinematic
simulator. Prints its figures; docs/benchmarks.md and the README keep them. Needs the
executable: ``DISOMP_ARDUPLANE=PATH`` or ``--arduplane PATH``.

    python benchmarks/bench_arduplane.py compare [--seeds 10] [--first-seed 0] [--steps 300]
    python benchmarks/bench_arduplane.py speed [--steps 100] [--repeats 3]

compare: DISOMP+ on ``paper``, each seed flown kinematic, lockstep SITL with our autopilot
and lockstep SITL with ArduPlane, one after the other (so the speeds are measured side by
side on the same machine): targets destroyed, coverage, the largest bank (flight-model
truth), the largest turn per step and the cross-track error (from the telemetry), and the
speed in simulated seconds per wall second (ArduPlane's includes its 45 s pre-roll).
speed: lockstep SITL of ``paper`` (2 UAVs) with ArduPlane, ``--repeats`` times, and whether
the summaries are the same but for timing (how reproducible a seed is); if not, which keys
differ and how much.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

from disomp_mav.kinematic import simulate
from disomp_mav.scenario import load_scenario
from sim_bridge.arduplane import find_arduplane
from sim_bridge.firmware import PREROLL_S
from sim_bridge.sitl import plan_sitl, run_lockstep


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _sitl(sc, planner, steps, seed, autopilot, binary):
    plan = plan_sitl(sc, planner=planner, steps=steps, seed=seed, autopilot=autopilot)
    t0 = time.perf_counter()
    r = run_lockstep(plan, arduplane=binary)
    wall = time.perf_counter() - t0
    s = r.run.summary
    flown = plan.end_t_s + (PREROLL_S if autopilot == "arduplane" else 0.0)
    return {"targets": s["targets_destroyed"], "coverage": s["coverage"], "bank": max(r.truth_max_bank_deg.values(), default=0.0),
            "turn": s["max_turn_deg"], "xtrack": s["sitl"]["cross_track_m"], "speed": flown / wall,
            "limit": plan.roll_limit_deg, "sep": s["min_separation_m"], "border": s["min_border_clearance_m"],
            "mission_s": plan.end_t_s,
            "summary": s}


def _mean(xs):
    return statistics.mean(xs) if xs else float("nan")


def _sd(xs):
    return statistics.stdev(xs) if len(xs) > 1 else 0.0


def compare(args) -> None:
    binary = find_arduplane(args.arduplane)
    sc = load_scenario(args.scenario)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    rows = {"kinematic": [], "ours": [], "arduplane": []}
    print(f"machine: {_machine()}")
    print(f"{args.scenario}, {args.planner}, {args.steps} steps, seeds {seeds[0]}-{seeds[-1]}, disomp_uav, lockstep")
    print("seed  kinematic tg/cov | ours tg/cov bank turn xtrack(med/p95/max) speed | "
          "arduplane tg/cov bank turn xtrack(med/p95/max) speed")
    for seed in seeds:
        t0 = time.perf_counter()
        k = simulate(sc, args.planner, args.steps, seed).summary
        k_speed = plan_sitl(sc, steps=args.steps).end_t_s / max(time.perf_counter() - t0, 1e-9)
        rows["kinematic"].append({"targets": k["targets_destroyed"], "coverage": k["coverage"], "turn": k["max_turn_deg"],
                                  "speed": k_speed})
        o = _sitl(sc, args.planner, args.steps, seed, "ours", None)
        a = _sitl(sc, args.planner, args.steps, seed, "arduplane", binary)
        rows["ours"].append(o)
        rows["arduplane"].append(a)

        def cell(r):
            x = r["xtrack"]
            return (f"{r['targets']:2d}/{100 * r['coverage']:5.1f}% {r['bank']:4.1f} {r['turn']:4.1f} "
                    f"{x['median']:5.1f}/{x['p95']:5.1f}/{x['max']:5.1f} x{r['speed']:5.1f}")
        print(f"{seed:4d}  {k['targets_destroyed']:2d}/{100 * k['coverage']:5.1f}% | {cell(o)} | {cell(a)}", flush=True)
    print(f"roll limit (ROLL_LIMIT_DEG and ours): {rows['ours'][0]['limit']:.1f} deg; turn limit "
          f"{sc.uav_model.max_turn_deg:g} deg per step")
    print("means over the seeds (+- standard deviation):")
    for name, rs in rows.items():
        line = (f"  {name:9s}: targets {_mean([r['targets'] for r in rs]):.2f} +- {_sd([r['targets'] for r in rs]):.2f}, "
                f"coverage {100 * _mean([r['coverage'] for r in rs]):.1f}% +- {100 * _sd([r['coverage'] for r in rs]):.1f}, "
                f"largest turn per step {max(r['turn'] for r in rs):.1f} deg")
        if name != "kinematic":
            line += (f", largest bank {max(r['bank'] for r in rs):.1f} deg, cross-track median "
                     f"{_mean([r['xtrack']['median'] for r in rs]):.1f} m, p95 {_mean([r['xtrack']['p95'] for r in rs]):.1f} m, "
                     f"max {max(r['xtrack']['max'] for r in rs):.1f} m, min separation {min(r['sep'] for r in rs):.0f} m, "
                     f"min border clearance {min(r['border'] for r in rs):.0f} m")
        line += f", speed x{statistics.median(r['speed'] for r in rs):.1f} (median)"
        print(line)
    for other in ("kinematic", "ours"):
        d = [a["targets"] - b["targets"] for a, b in zip(rows["arduplane"], rows[other])]
        dc = [a["coverage"] - b["coverage"] for a, b in zip(rows["arduplane"], rows[other])]
        n = len(d)
        print(f"  arduplane - {other}: targets {_mean(d):+.2f} (standard error {_sd(d) / n ** 0.5:.2f}), "
              f"coverage {100 * _mean(dc):+.1f} points (standard error {100 * _sd(dc) / n ** 0.5:.1f})")


def speed(args) -> None:
    binary = find_arduplane(args.arduplane)
    sc = load_scenario("paper")
    print(f"machine: {_machine()}")
    runs = []
    for k in range(args.repeats):
        r = _sitl(sc, "disomp+", args.steps, 0, "arduplane", binary)
        runs.append(r)
        print(f"run {k + 1}: paper, 2 ArduPlanes, {args.steps} steps ({r['mission_s']:.0f} s of mission "
              f"+ {PREROLL_S:.0f} s pre-roll): x{r['speed']:.1f} real time, {r['targets']} targets, "
              f"coverage {100 * r['coverage']:.2f}%", flush=True)
    print(f"median x{statistics.median(r['speed'] for r in runs):.1f} real time for 2 UAVs (lockstep)")
    base = json.dumps(_strip(runs[0]["summary"]), sort_keys=True)
    same = sum(json.dumps(_strip(r["summary"]), sort_keys=True) == base for r in runs)
    print(f"summaries identical to the first but for timing: {same} of {len(runs)}")
    if same < len(runs):
        first = _strip(runs[0]["summary"])
        for r in runs[1:]:
            other = _strip(r["summary"])
            print("  differing keys:", sorted(k for k in first if first[k] != other.get(k)))
        for key in ("coverage", "targets_destroyed", "min_separation_m", "max_turn_deg"):
            vals = [r["summary"][key] for r in runs]
            print(f"  {key}: {vals}")


def _strip(d):
    if isinstance(d, dict):
        return {k: _strip(v) for k, v in d.items() if k not in ("wall_s", "decision_ms", "workdir")}
    if isinstance(d, list):
        return [_strip(v) for v in d]
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arduplane", default=None, help="the ArduPlane SITL executable (default: $DISOMP_ARDUPLANE)")
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("compare")
    c.add_argument("--scenario", default="paper")
    c.add_argument("--planner", default="disomp+")
    c.add_argument("--seeds", type=int, default=10)
    c.add_argument("--first-seed", type=int, default=0)
    c.add_argument("--steps", type=int, default=300)
    c.set_defaults(func=compare)
    s = sub.add_parser("speed")
    s.add_argument("--steps", type=int, default=100)
    s.add_argument("--repeats", type=int, default=3)
    s.set_defaults(func=speed)
    args = ap.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
