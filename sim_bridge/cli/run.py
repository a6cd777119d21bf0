"""``disomp run``: one mission in the kinematic simulator."""

from __future__ import annotations

import time

from disomp_mav.scenario import BUILTIN_NAMES, GENERATED_PREFIX, load_scenario

from .common import planner_name, steps_int, seed_int


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="fly one mission in the kinematic simulator")
    p.add_argument("--scenario", default="paper", help=f"built-in ({', '.join(BUILTIN_NAMES)}, {GENERATED_PREFIX}N) or a TOML file")
    p.add_argument("--planner", type=planner_name, default="disomp", metavar="PLANNER",
                   help="the planner every UAV runs: disomp, disomp+, scan, scan-full, random, an installed one, or module:Class")
    p.add_argument("--steps", type=steps_int, default=None, help="steps to fly (default: the scenario's)")
    p.add_argument("--seed", type=seed_int, default=0, help="the random seed: the same seed, the same run")
    p.add_argument("--out", default="runs/latest", help="output folder")
    p.add_argument("--no-plot", action="store_true", help="skip mission.png")
    p.add_argument("--quiet", action="store_true", help="no progress (a bar on a terminal, a line every 5 s elsewhere) and no summary line")
    p.set_defaults(func=main)


def main(args) -> int:
    from disomp_mav.kinematic import simulate
    from disomp_mav.outputs import RECORD_FILES, prepare_out, write_run

    sc = load_scenario(args.scenario)
    prepare_out(args.out, RECORD_FILES + (() if args.no_plot else ("mission.png",)))
    t0 = time.perf_counter()
    result = simulate(sc, args.planner, args.steps, args.seed, progress=not args.quiet)
    out = write_run(result, args.out, plot=not args.no_plot)
    s = result.summary
    if not args.quiet:
        print(
            f"{s['scenario']} / {s['planner']} seed {s['seed']}: {s['steps']} steps, "
            f"{s['targets_destroyed']} targets destroyed (value {s['attack_value']:g}), "
            f"coverage {100 * s['coverage']:.1f}%, decision median {s['decision_ms']['median']} ms, "
            f"{time.perf_counter() - t0:.2f} s -> {out}"
        )
    return 0
