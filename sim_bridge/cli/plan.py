"""``disomp plan``: the planner offline, then every UAV's mission files, in one step."""

from __future__ import annotations

import sys
from pathlib import Path

from disomp_mav.scenario import BUILTIN_NAMES, GENERATED_PREFIX, load_scenario

from .common import planner_name, seed_int, steps_int
from .export import add_mission_args, export_run, mission_options


def add_parser(sub) -> None:
    p = sub.add_parser("plan", help="plan a mission offline and write each UAV's mission (WPL, .plan) and a GeoJSON map")
    p.add_argument("--scenario", default="paper", help=f"built-in ({', '.join(BUILTIN_NAMES)}, {GENERATED_PREFIX}N) or a TOML file")
    p.add_argument("--planner", type=planner_name, default="disomp", metavar="PLANNER",
                   help="the planner every UAV runs: disomp, disomp+, scan, scan-full, random, an installed one, or module:Class")
    p.add_argument("--steps", type=steps_int, default=None, help="steps to plan (default: the scenario's)")
    p.add_argument("--seed", type=seed_int, default=0, help="the random seed: the same seed, the same run")
    p.add_argument("--out", default="runs/plan", help="output folder: the run, mission_uavN.waypoints and .plan, mission.geojson")
    p.add_argument("--no-plot", action="store_true", help="skip mission.png")
    add_mission_args(p)
    p.set_defaults(func=main)


def main(args) -> int:
    from disomp_mav.export.run_dir import load_run
    from disomp_mav.kinematic import simulate
    from disomp_mav.outputs import RECORD_FILES, prepare_out, write_run

    sc = load_scenario(args.scenario)
    out = prepare_out(args.out, RECORD_FILES + (() if args.no_plot else ("mission.png",)))
    for old in list(out.glob("mission_uav*.waypoints")) + list(out.glob("mission_uav*.plan")):
        old.unlink()  # an earlier plan's missions, perhaps of UAVs this one has not
    result = simulate(sc, args.planner, args.steps, args.seed, progress=sys.stderr.isatty())
    write_run(result, out, plot=not args.no_plot)
    s = result.summary
    print(f"{s['scenario']} / {s['planner']} seed {s['seed']}: {s['steps']} steps planned, {s['targets_destroyed']} "
          f"targets destroyed, coverage {100 * s['coverage']:.1f}%")
    run = load_run(out)
    opts = mission_options(args, run)
    for fmt in ("wpl", "plan"):
        export_run(run, run.uavs, fmt, Path(out) / f"mission{'.waypoints' if fmt == 'wpl' else '.plan'}", opts,
                   say=print if fmt == "wpl" else (lambda *_: None))
    export_run(run, run.uavs, "geojson", Path(out) / "mission.geojson", opts)
    return 0
