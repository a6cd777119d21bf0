"""``disomp agent``: one UAV's planner agent over MAVLink, next to its autopilot (a companion computer)."""

from __future__ import annotations

import json


from .common import (planner_name, URL_HELP, UserError, add_clock_args, positive_float, seed_int, shared_pacer, steps_int,
                     sysid, url)


def add_parser(sub) -> None:
    p = sub.add_parser("agent", help="one UAV's planner agent, talking MAVLink to its autopilot")
    p.add_argument("--sysid", type=sysid, required=True, help="the UAV (its [[uav]] id and its autopilot's sysid)")
    p.add_argument("--scenario", default="paper", help="a built-in scenario's name or a scenario file (.toml)")
    p.add_argument("--connect", type=url, required=True, help=f"the link to the router or the autopilot: {URL_HELP}")
    p.add_argument("--planner", type=planner_name, default="disomp", metavar="PLANNER",
                   help="the planner every UAV runs: disomp, disomp+, scan, scan-full, random, an installed one, or module:Class")
    p.add_argument("--steps", type=steps_int, default=None, help="steps to fly (default: the scenario's)")
    p.add_argument("--seed", type=seed_int, default=0, help="the random seed: the same seed, the same run")
    p.add_argument("--airframe", default="disomp_uav", help="the aircraft whose cruise airspeed sets the step")
    p.add_argument("--airspeed-mps", type=positive_float, default=None, help="the airspeed to fly, instead of the airframe's")
    p.add_argument("--guided", choices=("reposition", "mission_item"), default="reposition",
                   help="guided waypoints as COMMAND_INT DO_REPOSITION (ArduPlane) or MISSION_ITEM_INT current=2")
    p.add_argument("--at-end", choices=("loiter", "rtl", "none"), default="loiter",
                   help="after the last step: circle its end in GUIDED, RTL, or leave the vehicle as it is")
    p.add_argument("--record", help="append one JSON line per decision here")
    add_clock_args(p)
    p.set_defaults(func=main)


def main(args) -> int:
    import dataclasses
    import time

    from disomp_mav.mavlink.drive import run_core
    from disomp_mav.mavlink.links import open_link
    from disomp_mav.scenario import load_scenario

    from ..fly import SILENT_FIRST_S, SILENT_WALL_S
    from ..sitl import make_agent_link, plan_sitl

    sc = load_scenario(args.scenario)
    if args.sysid not in {u.id for u in sc.uav}:
        raise UserError(f"--sysid: scenario {sc.name} has no UAV {args.sysid} (its UAVs: {', '.join(str(u.id) for u in sc.uav)})")
    plan = plan_sitl(sc, planner=args.planner, steps=args.steps, seed=args.seed, airframe=args.airframe,
                     airspeed_mps=args.airspeed_mps)
    life = plan.life(args.sysid)
    agent = make_agent_link(plan, args.sysid, timer=time.perf_counter)
    agent.cfg = dataclasses.replace(agent.cfg, guided=args.guided, at_end=args.at_end)
    agent.guided_mode = args.guided
    link = open_link(args.connect)
    record = open(args.record, "a", encoding="utf-8") if args.record else None
    shown = [0, 0]
    t0 = time.monotonic()
    said_at = [t0 + SILENT_FIRST_S - SILENT_WALL_S]

    def tick(now):
        if now is not None and agent.waiting_for and time.monotonic() >= said_at[0] + SILENT_WALL_S:
            said_at[0] = time.monotonic()
            err = getattr(link, "last_error", None)
            print(f"agent {args.sysid}: waiting for {agent.waiting_for} on {args.connect}"
                  f"{f' ({err})' if err else ''}, {said_at[0] - t0:.0f} s", flush=True)
        for t, text in agent.log[shown[0]:]:
            print(f"t {t:8.1f} s  {text}", flush=True)
        shown[0] = len(agent.log)
        if record is not None:
            for d in agent.decisions[shown[1]:]:
                record.write(json.dumps({"uav": args.sysid, **d}) + "\n")
            record.flush()
        shown[1] = len(agent.decisions)

    print(f"agent {args.sysid} ({args.planner}, scenario {sc.name}): steps {life.first_step}..{life.last_step - 1}, "
          f"one every {plan.clock.step_s:g} s at {plan.airspeed_mps:g} m/s; MAVLink on {args.connect}", flush=True)
    try:
        pacer = shared_pacer(args, f"agent {args.sysid}")
        # run until the mission is over, and a moment more for the last command to go out
        run_core(agent, {"mavlink": link}, pacer, default_link="mavlink", on_tick=tick,
                 stop=lambda: agent.done and pacer.now() > plan.clock.time_of(life.last_step) + 2.0)
    except KeyboardInterrupt:
        pass
    finally:
        tick(None)
        link.close()
        if record is not None:
            record.close()
    print(f"agent {args.sysid}: {len(agent.decisions)} decisions, state {agent.state.value}", flush=True)
    return 0 if agent.done or agent.decisions else 1
