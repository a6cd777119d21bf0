"""``disomp arduplane``: one UAV of a SITL run flown by the real ArduPlane on our airframe, paced
to the wall clock (the realtime run's vehicle process for ``--autopilot arduplane``)."""

from __future__ import annotations

from pathlib import Path

from .common import URL_HELP, UserError, add_clock_args, seed_int, shared_pacer, steps_int, sysid, url


def add_parser(sub) -> None:
    p = sub.add_parser("arduplane", help="one UAV flown by ArduPlane SITL on our JSBSim airframe, paced to the wall clock")
    p.add_argument("--sysid", type=sysid, required=True, help="the UAV (its [[uav]] id and the firmware's sysid)")
    p.add_argument("--scenario", default="paper", help="a built-in scenario's name or a scenario file (.toml)")
    p.add_argument("--steps", type=steps_int, default=None, help="steps to fly (default: the scenario's)")
    p.add_argument("--seed", type=seed_int, default=0, help="the random seed: the same seed, the same run")
    p.add_argument("--airframe", default="disomp_uav", help="disomp_uav (25 m/s) or c172x (50 m/s)")
    p.add_argument("--connect", type=url, required=True, help=f"the router (the UAV's onboard link): {URL_HELP}")
    p.add_argument("--arduplane", metavar="PATH", default=None, help="the ArduPlane SITL executable (default: $DISOMP_ARDUPLANE)")
    p.add_argument("--workdir", default=None, help="the firmware's folder (eeprom.bin, logs/, its log; default: a temporary one)")
    add_clock_args(p)
    p.set_defaults(func=main)


def main(args) -> int:
    import sys
    import tempfile

    from disomp_mav.mavlink.links import open_link
    from disomp_mav.scenario import load_scenario

    from ..arduplane import airframe_params, find_arduplane
    from ..firmware import FIRMWARE_LOST_EXIT, FirmwareConfig, FirmwareLost, FirmwareUav, fly_paced
    from ..sitl import TICK_S, plan_sitl

    binary = find_arduplane(args.arduplane)
    airframe_params(args.airframe)
    sc = load_scenario(args.scenario)
    if args.sysid not in {u.id for u in sc.uav}:
        raise UserError(f"--sysid: scenario {sc.name} has no UAV {args.sysid}")
    plan = plan_sitl(sc, steps=args.steps, seed=args.seed, airframe=args.airframe, autopilot="arduplane")
    life = plan.life(args.sysid)
    work = Path(args.workdir) if args.workdir else Path(tempfile.mkdtemp(prefix="disomp-arduplane-"))
    fw = FirmwareUav(plan, life, FirmwareConfig(binary, work, TICK_S), life.slot)
    link = open_link(args.connect)
    now_pacer = None
    if args.wall_origin is not None or (args.wall_origin_file and Path(args.wall_origin_file).exists()):
        now_pacer = shared_pacer(args, f"arduplane {args.sysid}")  # the run's clock runs already: pace from boot
    print(f"arduplane {args.sysid}: ArduPlane {binary} flying {args.airframe}, booting at mission time "
          f"{fw.boot_t_s:.1f} s in {fw.dir}; MAVLink to {args.connect} from its start ({life.start_t_s:.1f} s), "
          f"x{args.speedup:g}", flush=True)
    try:
        fly_paced(fw, link, lambda: shared_pacer(args, f"arduplane {args.sysid}"), say=lambda t: print(t, flush=True),
                  now_pacer=now_pacer)
    except KeyboardInterrupt:
        pass
    except FirmwareLost as exc:
        print(f"disomp arduplane: error: {exc}", file=sys.stderr, flush=True)
        return FIRMWARE_LOST_EXIT
    finally:
        fw.stop()
        link.close()
        st = fw.physics.stats
        print(f"arduplane {args.sysid}: {st.frames} frames answered, {st.resent} sent again, {st.restarts} restarts, "
              f"{st.bad} bad packets; largest bank {fw.max_bank_deg:.1f} deg", flush=True)
    return 0
