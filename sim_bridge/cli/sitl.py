"""``disomp sitl``: the scenario flown by planner agents over MAVLink on JSBSim vehicles."""

from __future__ import annotations

import sys
import time

from disomp_mav.scenario import BUILTIN_NAMES, GENERATED_PREFIX, load_scenario

from .common import planner_name, URL_HELP, UserError, add_clock_args, interrupted_record, steps_int, seed_int, url


def add_parser(sub) -> None:
    p = sub.add_parser("sitl", help="fly the scenario with planner agents over MAVLink on JSBSim vehicles")
    p.add_argument("--scenario", default="paper", help=f"built-in ({', '.join(BUILTIN_NAMES)}, {GENERATED_PREFIX}N) or a TOML file")
    p.add_argument("--planner", type=planner_name, default="disomp", metavar="PLANNER",
                   help="the planner every UAV runs: disomp, disomp+, scan, scan-full, random, an installed one, or module:Class")
    p.add_argument("--steps", type=steps_int, default=None, help="steps to fly (default: the scenario's)")
    p.add_argument("--seed", type=seed_int, default=0, help="the random seed: the same seed, the same run")
    p.add_argument("--airframe", default="disomp_uav", help="disomp_uav (25 m/s) or c172x (50 m/s)")
    p.add_argument("--autopilot", choices=("ours", "arduplane"), default="ours",
                   help="who flies each JSBSim aircraft: our autopilot, or the real ArduPlane SITL firmware "
                        "through ArduPilot's JSON physics interface (lockstep)")
    p.add_argument("--arduplane", metavar="PATH", default=None,
                   help="the ArduPlane SITL executable (default: $DISOMP_ARDUPLANE), e.g. an ArduPilot "
                        "build's build/sitl/bin/arduplane")
    p.add_argument("--out", default="runs/sitl", help="output folder")
    p.add_argument("--realtime", action="store_true",
                   help="router, world, each vehicle and each agent as processes on UDP, paced to the wall clock")
    p.add_argument("--gcs", type=url, default="udpout:127.0.0.1:14550",
                   help=f"realtime: the ground-station endpoint of the router ({URL_HELP}); QGroundControl and MAVProxy listen on 14550")
    add_clock_args(p)
    p.add_argument("--no-plot", action="store_true", help="skip mission.png")
    p.add_argument("--quiet", action="store_true", help="no progress (a bar on a terminal, a line every 5 s elsewhere) and no summary line")
    p.set_defaults(func=main)


def main(args) -> int:
    from ..sitl import plan_sitl, run_lockstep, write_sitl

    from disomp_mav.outputs import RECORD_FILES, prepare_out

    binary = None
    if args.autopilot == "arduplane":
        from ..arduplane import airframe_params, find_arduplane

        binary = find_arduplane(args.arduplane)
        airframe_params(args.airframe)
    elif args.arduplane:
        raise UserError("--arduplane: only with --autopilot arduplane")
    sc = load_scenario(args.scenario)
    prepare_out(args.out, RECORD_FILES + ("decisions.csv", "sitl.log")
                + (() if args.no_plot else ("mission.png",)))
    plan = plan_sitl(sc, planner=args.planner, steps=args.steps, seed=args.seed, airframe=args.airframe,
                     autopilot=args.autopilot)
    progress = not args.quiet
    t0 = time.perf_counter()
    if args.realtime:
        from ..realtime import run_realtime

        result = run_realtime(plan, args.out, speedup=args.speedup, gcs=args.gcs, progress=progress,
                              log=None if args.quiet else print, arduplane=binary)
    else:
        result = run_lockstep(plan, args.out, progress=progress, arduplane=binary)
    if result.interrupted:
        return interrupted_record(result, args.out, "sitl")
    out = write_sitl(result, args.out, plot=not args.no_plot)
    for w in result.warnings:
        print(f"disomp sitl: warning: {w}", file=sys.stderr)
    s = result.run.summary
    if not args.quiet:
        wall = time.perf_counter() - t0
        flight = plan.steps * plan.clock.step_s
        sep = s["min_separation_m"]
        who = "ArduPlane" if plan.autopilot == "arduplane" else "our autopilot"
        print(f"{s['scenario']} / {s['planner']} SITL ({plan.airframe}, {s['mode']}, {who}) seed {s['seed']}: {s['steps']} steps "
              f"({flight:.0f} s of flight, x{flight / wall:.0f} real time), {s['targets_destroyed']} targets destroyed "
              f"(value {s['attack_value']:g}), coverage {100 * s['coverage']:.1f}%, "
              f"min separation {'-' if sep is None else f'{sep:.0f} m'}, max bank {max((v['max_bank_deg'] for v in s['sitl']['vehicles'].values()), default=0):.1f} deg "
              f"(limit {plan.roll_limit_deg:.1f}), {wall:.1f} s -> {out}")
    return 0
