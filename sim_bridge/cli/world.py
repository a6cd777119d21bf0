"""``disomp world``: the ground truth (targets, threats, sensing, strikes, ADSB_VEHICLE) as a process."""

from __future__ import annotations

from .common import (URL_HELP, UserError, add_clock_args, positive_float, seed_int, shared_pacer, steps_int,
                     sysid_url, url)


def add_parser(sub) -> None:
    p = sub.add_parser("world", help="the ground truth: targets, threats, sensing, strikes, ADSB_VEHICLE")
    p.add_argument("--scenario", default="paper", help="a built-in scenario's name or a scenario file (.toml)")
    p.add_argument("--connect", type=url, default="udpout:127.0.0.1:14560", help=f"the world's link to the router: {URL_HELP}")
    p.add_argument("--uav-link", action="append", type=sysid_url, default=[], metavar="SYSID=URL",
                   help="send UAV SYSID's camera reports on a link of its own")
    p.add_argument("--seed", type=seed_int, default=0, help="the random seed: the same seed, the same run")
    p.add_argument("--airframe", default="disomp_uav", help="the aircraft whose cruise airspeed sets the step")
    p.add_argument("--airspeed-mps", type=positive_float, default=None, help="the UAVs' airspeed, instead of the airframe's")
    p.add_argument("--steps", type=steps_int, default=None, help="steps to fly (default: the scenario's)")
    add_clock_args(p)
    p.add_argument("--duration-s", type=positive_float, default=None, help="stop after this many wall seconds (default: when stopped)")
    p.set_defaults(func=main)


def main(args) -> int:
    from disomp_mav.scenario import load_scenario

    from ..drivers import run_world
    from ..sitl import plan_sitl
    from ..world import World

    sc = load_scenario(args.scenario)
    uav_links = dict(args.uav_link)
    if len(uav_links) < len(args.uav_link):
        raise UserError("--uav-link: a UAV given twice")
    plan = plan_sitl(sc, steps=args.steps, seed=args.seed, airframe=args.airframe, airspeed_mps=args.airspeed_mps)
    world = World(plan.flown, seed=args.seed, clock=plan.clock, steps=plan.steps)

    def report(w, now):
        alive = int(w.targets.alive.sum())
        print(f"t {now:7.1f} s  {len(w.positions)} UAVs heard, {alive}/{len(w.targets.ids)} targets alive, "
              f"{sum(e.kind == 'destroyed' for e in w.events)} destroyed", flush=True)

    print(f"world: scenario {sc.name}, {len(sc.target)} targets, {len(sc.threat)} threats, a step every "
          f"{plan.clock.step_s:g} s; MAVLink on {args.connect}", flush=True)
    try:
        pacer = shared_pacer(args, "world")
        run_world(world, args.connect, uav_links, seconds=args.duration_s, report=report, pacer=pacer)
    except KeyboardInterrupt:
        pass
    for e in world.events:
        print(f"t {e.t_s:7.1f} s  UAV {e.uav} {e.kind} target {e.target}", flush=True)
    return 0
