"""``disomp fly``: the agents and the world against autopilots that are already flying."""

from __future__ import annotations

import sys

from disomp_mav.scenario import load_scenario
from disomp_mav.turn import roll_limit_line

from .common import planner_name, URL_HELP, UserError, interrupted_record, positive_float, seed_int, speedup, steps_int, sysid_url, url


def add_parser(sub) -> None:
    p = sub.add_parser("fly", help="run the agents and the world against autopilots that are already flying")
    p.add_argument("--scenario", default="paper", help="a built-in scenario's name or a scenario file (.toml)")
    p.add_argument("--connect", action="append", type=sysid_url, default=[], metavar="SYSID=URL",
                   help=f"UAV SYSID's autopilot: {URL_HELP} (ArduPilot SITL: tcp:127.0.0.1:5760 + 10 x instance)")
    p.add_argument("--launch-arduplane", action="store_true",
                   help="start one ArduPlane SITL (its built-in plane model) per UAV at its start point, take it off "
                        "to LOITER and fly it; stopped at the end")
    p.add_argument("--arduplane", metavar="PATH", default=None,
                   help="with --launch-arduplane: the ArduPlane SITL executable (default: $DISOMP_ARDUPLANE)")
    p.add_argument("--launch-px4", action="store_true",
                   help="start one PX4 SITL (its SIH airplane) per UAV at its start point, take it off to Hold and "
                        "fly it (at 15 m/s, its trim airspeed, unless --airspeed-mps); stopped at the end")
    p.add_argument("--px4", metavar="DIR", default=None,
                   help="with --launch-px4: the PX4 SITL folder, bin/px4 and etc/ (default: $DISOMP_PX4)")
    p.add_argument("--planner", type=planner_name, default="disomp", metavar="PLANNER",
                   help="the planner every UAV runs: disomp, disomp+, scan, scan-full, random, an installed one, or module:Class")
    p.add_argument("--steps", type=steps_int, default=None, help="steps to fly (default: the scenario's)")
    p.add_argument("--seed", type=seed_int, default=0, help="the random seed: the same seed, the same run")
    p.add_argument("--airframe", default="disomp_uav", help="whose cruise airspeed sets the step, unless --airspeed-mps")
    p.add_argument("--airspeed-mps", type=positive_float, default=None, help="the airspeed the aircraft fly (DO_CHANGE_SPEED)")
    p.add_argument("--speedup", type=speedup, default=1.0, help="the autopilots' simulation speed-up (1 for real aircraft)")
    p.add_argument("--gcs", type=url, default=None, help="also route everything to a ground station here")
    p.add_argument("--guided", choices=("reposition", "mission_item"), default="reposition", help="how a step's point goes: DO_REPOSITION, or MISSION_ITEM_INT with current = 2 (ArduPilot's guided waypoint)")
    p.add_argument("--at-end", choices=("loiter", "rtl", "none"), default="loiter",
                   help="after the last step: circle its end in GUIDED, RTL, or leave the vehicle as it is")
    p.add_argument("--out", default="runs/fly", help="the output folder")
    p.add_argument("--no-plot", action="store_true", help="write no figures")
    p.set_defaults(func=main)


def main(args) -> int:
    from ..fly import run_fly
    from ..sitl import plan_sitl, write_sitl

    sc = load_scenario(args.scenario)
    connects = {}
    for sid, addr in args.connect:
        if sid in connects:
            raise UserError(f"--connect: UAV {sid} given twice")
        connects[sid] = addr
    if args.launch_arduplane + args.launch_px4 + bool(connects) != 1:
        raise UserError("--connect SYSID=URL for each autopilot, or --launch-arduplane, or --launch-px4 (one of them)")
    if args.arduplane and not args.launch_arduplane:
        raise UserError("--arduplane: only with --launch-arduplane")
    if args.px4 and not args.launch_px4:
        raise UserError("--px4: only with --launch-px4")
    airspeed = args.airspeed_mps if args.airspeed_mps is not None or not args.launch_px4 else PX4_TRIM_MPS
    plan = plan_sitl(sc, planner=args.planner, steps=args.steps, seed=args.seed, airframe=args.airframe,
                     airspeed_mps=airspeed)
    fleet = []
    if args.launch_arduplane:
        fleet = _launch(plan, args)
        connects = {a.uav: a.url for a in fleet}
    elif args.launch_px4:
        fleet = _launch_px4(plan, args)
        connects = {a.uav: a.url for a in fleet}
    m = plan.scenario.uav_model
    print(f"fly: {sc.name}, {len(connects)} UAVs, a step every {plan.clock.step_s:g} s, x{args.speedup:g}; "
          f"{roll_limit_line(m.step_m, m.max_turn_deg, plan.airspeed_mps)}", flush=True)
    try:
        result = run_fly(plan, connects, args.out, speedup=args.speedup, gcs=args.gcs,
                         log=lambda text: print(text, flush=True),
                         agent_options={"guided": args.guided, "at_end": args.at_end})
    except KeyboardInterrupt:
        print("fly: interrupted", file=sys.stderr)
        return 130
    finally:
        if fleet and args.launch_px4:
            from ..px4 import stop_px4_fleet

            stop_px4_fleet(fleet)
        elif fleet:
            from ..arduplane import stop_fleet

            stop_fleet(fleet)
    if result.interrupted:
        return interrupted_record(result, args.out, "fly")
    write_sitl(result, args.out, plot=not args.no_plot)
    s = result.run.summary
    print(f"fly: {s['steps']} steps, {s['targets_destroyed']} targets destroyed, coverage {100 * s['coverage']:.1f}% -> {args.out}")
    return 0


PX4_TRIM_MPS = 15.0   # the PX4 SIH airplane's FW_AIRSPD_TRIM (its FW_AIRSPD_MAX is 20)


def _launch_px4(plan, args):
    """One PX4 SIH airplane per UAV of the plan, circling in Hold above its start point at the
    cruise altitude, its trim airspeed the mission's, at ``--speedup``."""
    from pathlib import Path

    from ..px4 import find_px4, launch_px4_fleet

    px4_dir = find_px4(args.px4)
    alt = plan.flown.area.origin_alt_m
    homes = {u.uav: (u.lat_deg, u.lon_deg, alt) for u in plan.uavs}
    print(f"fly: starting {len(homes)} PX4s ({px4_dir}) at the UAVs' start points, x{args.speedup:g}", flush=True)
    fleet = launch_px4_fleet(px4_dir, homes, Path(args.out) / "px4", speed_factor=args.speedup,
                             params={u: {"FW_AIRSPD_TRIM": plan.airspeed_mps} for u in homes},
                             takeoff_alt_m=plan.flown.uav_model.cruise_alt_m)
    for a in fleet:
        print(f"fly: UAV {a.uav}: PX4 in Hold at {a.bringup.rel_alt_m:.0f} m, MAVLink on {a.url} "
              f"(log: {a.process.workdir / 'px4.log'})", flush=True)
    return fleet


def _launch(plan, args):
    """One ArduPlane per UAV of the plan, on its built-in model, flying in LOITER above its
    start point at the cruise altitude, with the mission's ROLL_LIMIT_DEG and airspeed."""
    from pathlib import Path

    from ..arduplane import find_arduplane, launch_fleet, plane_defaults

    binary = find_arduplane(args.arduplane)
    alt = plan.flown.area.origin_alt_m
    homes = {u.uav: (u.lat_deg, u.lon_deg, alt, u.heading_deg) for u in plan.uavs}
    params = {u: {"ROLL_LIMIT_DEG": round(plan.roll_limit_deg, 2), "AIRSPEED_CRUISE": plan.airspeed_mps} for u in homes}
    print(f"fly: starting {len(homes)} ArduPlanes ({binary}) at the UAVs' start points, x{args.speedup:g}", flush=True)
    fleet = launch_fleet(binary, homes, Path(args.out) / "arduplane", speedup=args.speedup, params=params,
                         takeoff_alt_m=plan.flown.uav_model.cruise_alt_m, defaults=plane_defaults(binary))
    for a in fleet:
        print(f"fly: UAV {a.uav}: ArduPlane in LOITER at {a.bringup.rel_alt_m:.0f} m, MAVLink on {a.url} "
              f"(log: {a.process.log})", flush=True)
    return fleet
