"""SITL benchmarks: how SITL compares with the kinematic simulator, how fast lockstep runs,
and the latencies of a realtime run. Prints its figures; docs/benchmarks.md keeps them.

    python benchmarks/bench_sitl.py compare [--seeds 10] [--steps 500] [--scenario paper]
    python benchmarks/bench_sitl.py speed [--uavs 2,4,8,16] [--steps 500] [--baseline REV] [--repeat N]
    python benchmarks/bench_sitl.py realtime [--speedup 20] [--steps 60]

compare: the same seeds flown in SITL (lockstep) and in the kinematic simulator; mean
targets destroyed and coverage of each, with the paired differences, and SITL's invariants.
speed: lockstep SITL of ``paper`` with N UAVs (the two of the paper, then more on a ring),
as a multiple of real time, each run in a fresh process; with ``--baseline REV`` the code of
that git revision is run beside it, alternately, and bare JSBSim stepping the same airframes. realtime: one realtime run; each agent's decision time, and the
end-to-end latency from the telemetry frame a decision used to the waypoint command it
caused, both timed at the router (in virtual time, and in wall time at the speedup).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from disomp_mav.kinematic import simulate
from disomp_mav.scenario import UavStart, load_scenario


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _sd(values) -> float:
    return statistics.stdev(values) if len(values) > 1 else 0.0


def _sitl(job):
    from sim_bridge.sitl import plan_sitl, run_lockstep

    name, planner, seed, steps, airframe = job
    t0 = time.perf_counter()
    r = run_lockstep(plan_sitl(load_scenario(name), planner=planner, steps=steps, seed=seed, airframe=airframe))
    s = r.run.summary
    return {"seed": seed, "targets": s["targets_destroyed"], "coverage": s["coverage"], "sep": s["min_separation_m"],
            "border": s["min_border_clearance_m"], "threat": s["min_threat_clearance_m"], "turn": s["max_turn_deg"],
            "bank": max(r.truth_max_bank_deg.values()), "limit": r.plan.roll_limit_deg, "wall_s": time.perf_counter() - t0}


def compare(args) -> None:
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    sc = load_scenario(args.scenario)
    kin = {s: simulate(sc, args.planner, args.steps, s).summary for s in seeds}
    with ProcessPoolExecutor(args.workers) as ex:
        sitl = {r["seed"]: r for r in ex.map(_sitl, [(args.scenario, args.planner, s, args.steps, args.airframe) for s in seeds])}
    print(f"machine: {_machine()}")
    print(f"{args.scenario}, {args.planner}, {args.steps} steps, seeds {seeds[0]}-{seeds[-1]}, SITL on {args.airframe} (lockstep)")
    print("seed  kinematic targets / coverage   SITL targets / coverage   SITL min sep / border / threat / max turn / max bank")
    for s in seeds:
        k, r = kin[s], sitl[s]
        print(f"{s:4d}  {k['targets_destroyed']:8d} / {100 * k['coverage']:5.1f}%          {r['targets']:6d} / {100 * r['coverage']:5.1f}%"
              f"        {r['sep']!s:>8} / {r['border']!s:>7} / {r['threat']!s:>7} / {r['turn']:5.1f} / {r['bank']:4.1f} (limit {r['limit']:.1f})")
    kt = [kin[s]["targets_destroyed"] for s in seeds]
    st = [sitl[s]["targets"] for s in seeds]
    diff = [a - b for a, b in zip(st, kt)]
    sd = statistics.stdev(diff) if len(diff) > 1 else 0.0
    print(f"mean targets destroyed: kinematic {statistics.mean(kt):.2f} +- {_sd(kt):.2f}, "
          f"SITL {statistics.mean(st):.2f} +- {_sd(st):.2f}; SITL - kinematic {statistics.mean(diff):+.2f} "
          f"(paired sd {sd:.2f}, standard error {sd / math.sqrt(len(diff)):.2f})")
    kc = [kin[s]["coverage"] for s in seeds]
    scv = [sitl[s]["coverage"] for s in seeds]
    print(f"mean coverage: kinematic {100 * statistics.mean(kc):.1f}%, SITL {100 * statistics.mean(scv):.1f}%")
    print(f"SITL wall time per run: median {statistics.median(r['wall_s'] for r in sitl.values()):.1f} s")


def _ring(n: int):
    """``paper`` with n UAVs: the paper's two, then the others on a ring of 6 km about the centre."""
    sc = load_scenario("paper")
    uavs = list(sc.uav)
    for i in range(len(uavs), n):
        a = 2 * math.pi * i / n
        uavs.append(UavStart(i + 1, 10000.0 + 6000.0 * math.cos(a), 10000.0 + 6000.0 * math.sin(a)))
    return dataclasses.replace(sc, uav=tuple(uavs[:n]))


# one lockstep run of _ring(n) in a fresh process, on the code its PYTHONPATH gives; prints
# wall seconds, flight seconds and the summary's targets destroyed and coverage
_SPEED_ONE = """
import json, sys, time
from bench_sitl import _ring
from sim_bridge.sitl import plan_sitl, run_lockstep
n, steps = int(sys.argv[1]), int(sys.argv[2])
plan = plan_sitl(_ring(n), steps=steps, seed=0)
t0, c0 = time.perf_counter(), time.process_time()
s = run_lockstep(plan).run.summary
print(json.dumps({"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0, "flight": plan.end_t_s,
                  "targets": s["targets_destroyed"], "coverage": s["coverage"]}))
"""
# the same flight time of n bare disomp_uav airframes, JSBSim alone at 100 Hz on trim controls
_BARE = """
import json, sys, time
from vehicles.fdm import Controls, Fdm
n, seconds = int(sys.argv[1]), float(sys.argv[2])
fdms = [Fdm("disomp_uav", -35.3, 149.1, 584.0, 0.0, 100.0, rate_hz=100.0) for _ in range(n)]
c = Controls(throttle=fdms[0].airframe.trim_throttle)
for f in fdms:
    f.step(c)
t0, c0 = time.perf_counter(), time.process_time()
for _ in range(int(seconds * 100)):
    for f in fdms:
        f._fdm.run()
print(json.dumps({"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0, "flight": seconds}))
"""


def _one(code: str, root: Path, *argv) -> dict:
    env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{Path(__file__).resolve().parent}"}
    # run in ``root``: a ``-c`` script puts its working directory first on sys.path
    done = subprocess.run([sys.executable, "-c", code, *map(str, argv)], env=env, cwd=root, capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def speed(args) -> None:
    """Lockstep SITL of ``_ring(n)``, each run in its own process; with ``--baseline REV``
    the same runs on the code of that git revision, alternated with this code's in one run
    (the machines are noisy: the ratio is the fair figure), and bare JSBSim beside them."""
    root = Path(__file__).resolve().parent.parent
    print(f"machine: {_machine()}")
    print(f"lockstep SITL, paper, {args.steps} steps, disomp_uav (a step is 8 s: {args.steps * 8} s of flight per UAV)")
    with tempfile.TemporaryDirectory() as tmp:
        base = None
        if args.baseline:
            base = Path(tmp) / "baseline"
            base.mkdir()
            rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", args.baseline], capture_output=True, text=True,
                                 check=True).stdout.strip()
            archive = subprocess.run(["git", "-C", str(root), "archive", rev], capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
            print(f"baseline: {args.baseline} ({rev}), in the same run")
        for n in [int(x) for x in args.uavs.split(",")]:
            runs = {"now": [], "baseline": [], "bare": []}
            for rep in range(args.repeat):  # alternated, so that a busy spell of the machine hits both
                runs["now"].append(_one(_SPEED_ONE, root, n, args.steps))
                if base is not None:
                    runs["baseline"].append(_one(_SPEED_ONE, base, n, args.steps))
                runs["bare"].append(_one(_BARE, root, n, min(runs["now"][-1]["flight"], 600.0)))
            now = runs["now"][-1]

            def x(key, clock):
                return statistics.median(r["flight"] / r[clock] for r in runs[key])

            line = (f"{n:3d} UAVs ({args.repeat} runs, median): {x('now', 'wall'):6.1f}x real time, {x('now', 'cpu'):6.1f}x "
                    f"on CPU time ({now['targets']} targets, coverage {100 * now['coverage']:.1f}%)")
            if base is not None:
                old = runs["baseline"][-1]
                line += (f"; baseline {x('baseline', 'wall'):6.1f}x / {x('baseline', 'cpu'):6.1f}x ({old['targets']} targets, "
                         f"coverage {100 * old['coverage']:.1f}%): {x('now', 'wall') / x('baseline', 'wall'):.2f} / "
                         f"{x('now', 'cpu') / x('baseline', 'cpu'):.2f} times as fast")
            line += f"; bare JSBSim {x('bare', 'wall'):6.1f}x / {x('bare', 'cpu'):6.1f}x"
            print(line, flush=True)


def realtime(args) -> None:
    from disomp_mav.mavlink.ids import VIRTUAL_EPOCH_US
    from disomp_mav.mavlink.tlog import iter_tlog

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rt"
        cmd = [sys.executable, "-m", "sim_bridge.cli", "sitl", "--realtime", "--speedup", str(args.speedup), "--steps",
               str(args.steps), "--out", str(out), "--gcs", "udpin:127.0.0.1:0", "--quiet", "--no-plot"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t0
        s = json.loads((out / "summary.json").read_text())
        gpi = {}      # sysid -> [router time of each of its vehicle's GLOBAL_POSITION_INT]
        cmds = {}     # sysid -> [router time of each DO_REPOSITION its agent sent]
        for stamp, fr in iter_tlog(out / "tlogs" / "merged.tlog"):
            t = (stamp - VIRTUAL_EPOCH_US) / 1e6
            if fr.msgid == 33 and fr.compid == 1:
                gpi.setdefault(fr.sysid, []).append(t)
            elif fr.msgid == 75 and fr.compid == 191:
                # COMMAND_INT: param2 at byte 4, command at 28; a decision's DO_REPOSITION has no
                # change-mode flag (the one taking control has)
                flags = struct.unpack_from("<f", fr.payload.ljust(35, b"\0"), 4)[0]
                command = struct.unpack_from("<H", fr.payload.ljust(35, b"\0"), 28)[0]
                if command == 192 and flags == 0.0:
                    cmds.setdefault(fr.sysid, []).append(t)
        import bisect

        lat = []
        for sysid, ts in cmds.items():
            g = gpi.get(sysid, [])
            for t in ts:
                i = bisect.bisect_right(g, t) - 1
                if i >= 0:
                    lat.append(t - g[i])
        dec = [json.loads(line)["decision_ms"] for f in (out / "logs").glob("agent*.jsonl")
               for line in f.read_text().splitlines() if line.strip()]
    lat.sort()
    print(f"machine: {_machine()}")
    print(f"realtime SITL, paper, 2 UAVs, {args.steps} steps at x{args.speedup:g}: {wall:.1f} s of wall time, "
          f"{s['sitl']['decisions']} decisions")
    print(f"decision time (agent process, wall): median {statistics.median(dec):.3f} ms, p99 {sorted(dec)[int(0.99 * (len(dec) - 1))]:.3f} ms")
    med, p99 = statistics.median(lat), lat[int(0.99 * (len(lat) - 1))]
    print(f"telemetry frame -> waypoint command, at the router: median {1000 * med:.0f} ms, p99 {1000 * p99:.0f} ms of virtual time "
          f"= {1000 * med / args.speedup:.1f} / {1000 * p99 / args.speedup:.1f} ms of wall time "
          f"(the frame is the newest position the router had seen; positions come at 4 Hz)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    c = sub.add_parser("compare")
    c.add_argument("--scenario", default="paper")
    c.add_argument("--planner", default="disomp")
    c.add_argument("--seeds", type=int, default=10)
    c.add_argument("--first-seed", type=int, default=0)
    c.add_argument("--steps", type=int, default=500)
    c.add_argument("--airframe", default="disomp_uav")
    c.add_argument("--workers", type=int, default=2)
    c.set_defaults(func=compare)
    s = sub.add_parser("speed")
    s.add_argument("--uavs", default="2,4,8,16")
    s.add_argument("--steps", type=int, default=500)
    s.add_argument("--baseline", default=None, help="a git revision to measure beside this code (e.g. HEAD~3)")
    s.add_argument("--repeat", type=int, default=1)
    s.set_defaults(func=speed)
    r = sub.add_parser("realtime")
    r.add_argument("--speedup", type=float, default=20.0)
    r.add_argument("--steps", type=int, default=60)
    r.set_defaults(func=realtime)
    args = ap.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
