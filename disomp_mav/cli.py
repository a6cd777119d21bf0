"""The ``disomp`` command: thin wrappers over the library."""

from __future__ import annotations

import argparse
import sys
import time

from .scenario import BUILTIN_NAMES, ScenarioError, fields_table, load_scenario, scenario_to_toml

__all__ = ["main"]

_PLANNERS = ("disomp", "scan", "random")


def _run(args) -> int:
    from .kinematic import simulate
    from .outputs import write_run

    sc = load_scenario(args.scenario)
    t0 = time.perf_counter()
    result = simulate(sc, args.planner, args.steps, args.seed, progress=sys.stderr.isatty() and not args.quiet)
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


def _campaign(args) -> int:
    from .campaign import run_campaign, write_campaign

    sc = load_scenario(args.scenario)
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    bad = [p for p in planners if p not in _PLANNERS]
    if bad or not planners:
        raise ScenarioError(f"--planners: unknown planner {bad[0] if bad else '(none)'!r} (known: {', '.join(_PLANNERS)})")
    result = run_campaign(sc, planners, args.runs, args.steps or sc.steps, args.workers, progress=sys.stderr.isatty())
    out = write_campaign(result, args.out)
    for p, data in result["planners"].items():
        t, c = data["targets_destroyed"], data["coverage"]
        print(
            f"{p:>7}: targets destroyed {t['mean']:.2f} +- {t['std']:.2f} (95% CI {t['ci95'][0]:.2f}..{t['ci95'][1]:.2f}), "
            f"coverage {100 * c['mean']:.1f}% +- {100 * c['std']:.1f}"
        )
    print(f"-> {out}")
    return 0


def _scenario(args) -> int:
    if args.fields:
        sys.stdout.write(fields_table())
    elif args.name is None:
        print("\n".join(BUILTIN_NAMES))
    else:
        sys.stdout.write(scenario_to_toml(load_scenario(args.name)))
    return 0


def _vehicle(args) -> int:
    # The CLI is where the packages are wired together (DESIGN.md section 2): imported here,
    # so that the planner never depends on the flight model.
    from disomp_mav.mavlink.links import open_link
    from disomp_mav.mavlink.url import UrlError, parse_url
    from vehicles.drivers import run_realtime
    from vehicles.fdm import AIRFRAMES
    from vehicles.mavlink_face import VehicleMavlink
    from vehicles.vehicle import Vehicle

    if args.airframe not in AIRFRAMES:
        raise ScenarioError(f"--airframe: unknown airframe {args.airframe!r} (known: {', '.join(AIRFRAMES)})")
    try:
        lat, lon, alt = (float(v) for v in args.home.split(","))
    except ValueError:
        raise ScenarioError(f"--home: expected LAT,LON,ALT_M, got {args.home!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise ScenarioError(f"--home: {lat},{lon} is not a WGS84 position")
    if not 1 <= args.sysid <= 250:
        raise ScenarioError(f"--sysid: must be 1..250, got {args.sysid}")
    try:
        parse_url(args.connect)
    except UrlError as exc:
        raise ScenarioError(f"--connect: {exc}") from None
    vehicle = Vehicle.air_start(args.sysid, args.airframe, lat, lon, alt, args.heading_deg, args.alt_agl_m)
    face = VehicleMavlink(vehicle)
    link = open_link(args.connect)

    def report(v):
        s = v.state
        print(f"t {s.t_s:7.1f} s  sysid {v.sysid}  {v.mode.name:<6} {s.lat_deg:.7f},{s.lon_deg:.7f}  alt {s.alt_m - v.home[2]:6.1f} m  "
              f"heading {s.yaw_deg:5.1f}  airspeed {s.airspeed_mps:4.1f} m/s", flush=True)

    print(f"vehicle {args.sysid} ({args.airframe}) air-started at {lat:.7f},{lon:.7f}, {args.alt_agl_m:g} m above "
          f"{alt:g} m, heading {args.heading_deg:g}; MAVLink on {args.connect}, x{args.speedup:g} real time", flush=True)
    try:
        run_realtime(vehicle, face, link, args.speedup, seconds=args.duration_s, report=report)
    except KeyboardInterrupt:
        pass
    finally:
        link.close()
        st = face.stats
        print(f"vehicle {args.sysid}: received {st.received}, sent {st.sent}, dropped {st.bad} corrupt and {st.unknown} unknown frames")
    return 0


def _router(args) -> int:
    import signal

    from sim_bridge.drivers import ConfigError, Endpoint, RouterConfig, RouterServer, config_from_dict, load_config

    try:
        cfg = load_config(args.config) if args.config else config_from_dict({})
        eps = list(cfg.endpoints)
        owners = {}
        for spec in args.onboard:
            name, _, sysid = spec.partition("=")
            if not sysid.isdigit():
                raise ConfigError(f"--onboard: expected NAME=SYSID, got {spec!r}")
            owners[name] = int(sysid)
        for flag, mode in (("udpin", "udpin"), ("udpout", "udpout"), ("tcp", "tcpin")):
            for spec in getattr(args, flag):
                name, _, addr = spec.partition("=")
                if not name or not addr:
                    raise ConfigError(f"--{flag}: expected NAME=HOST:PORT, got {spec!r}")
                kind = "onboard" if name in owners else "ground"
                eps.append(Endpoint(name, f"{mode}:{addr}", kind, owners.get(name)))
        if not args.no_gcs and not any(e.name == "gcs" for e in eps):
            eps.append(Endpoint("gcs", f"udpin:{args.gcs_host}:14550"))
        cfg = RouterConfig(tuple(eps), cfg.uav, cfg.ground, cfg.seed if args.seed is None else args.seed,
                           args.tlog_dir or cfg.tlog_dir)
        server = RouterServer(cfg)
    except (ConfigError, OSError) as exc:
        raise ScenarioError(str(exc)) from None
    print("router: " + ", ".join(f"{e.name}={e.url}" + (f" (UAV {e.owner})" if e.owner else "") for e in cfg.endpoints)
          + (f"; tlogs in {cfg.tlog_dir}" if cfg.tlog_dir else ""), flush=True)
    signal.signal(signal.SIGUSR1, lambda *_: print(server.stats_table(), flush=True))
    try:
        server.run(seconds=args.duration_s)
    except KeyboardInterrupt:
        pass
    finally:
        print(server.stats_table(), flush=True)
        server.close()
    return 0


def _world(args) -> int:
    from sim_bridge.drivers import ConfigError, run_world
    from sim_bridge.world import World

    sc = load_scenario(args.scenario)
    uav_links = {}
    for spec in args.uav_link:
        sysid, _, url = spec.partition("=")
        if not sysid.isdigit() or not url:
            raise ScenarioError(f"--uav-link: expected SYSID=URL, got {spec!r}")
        uav_links[int(sysid)] = url
    world = World(sc, seed=args.seed)

    def report(w, now):
        alive = int(w.targets.alive.sum())
        print(f"t {now:7.1f} s  {len(w.positions)} UAVs heard, {alive}/{len(w.targets.ids)} targets alive, "
              f"{sum(e.kind == 'destroyed' for e in w.events)} destroyed", flush=True)

    print(f"world: scenario {sc.name}, {len(sc.target)} targets, {len(sc.threat)} threats; MAVLink on {args.connect}", flush=True)
    try:
        run_world(world, args.connect, uav_links, args.speedup, args.duration_s, report=report)
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from None
    except KeyboardInterrupt:
        pass
    for e in world.events:
        print(f"t {e.t_s:7.1f} s  UAV {e.uav} {e.kind} target {e.target}")
    return 0


def _positive(text: str) -> int:
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="disomp", description="DISOMP cooperative search-and-attack planning for fixed-wing UAVs.")
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly one mission in the kinematic simulator")
    run.add_argument("--scenario", default="paper", help=f"built-in ({', '.join(BUILTIN_NAMES)}) or a TOML file")
    run.add_argument("--planner", choices=_PLANNERS, default="disomp")
    run.add_argument("--steps", type=_positive, default=None, help="steps to fly (default: the scenario's)")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--out", default="runs/latest", help="output folder")
    run.add_argument("--no-plot", action="store_true", help="skip mission.png")
    run.add_argument("--quiet", action="store_true")
    run.set_defaults(func=_run)

    camp = sub.add_parser("campaign", help="seeds 0..N-1 of several planners, on all cores")
    camp.add_argument("--scenario", default="paper")
    camp.add_argument("--planners", default="disomp,scan")
    camp.add_argument("--runs", type=_positive, default=20)
    camp.add_argument("--steps", type=_positive, default=None)
    camp.add_argument("--workers", type=_positive, default=None, help="processes (default: all cores)")
    camp.add_argument("--out", default="runs/campaign")
    camp.set_defaults(func=_campaign)

    veh = sub.add_parser("vehicle", help="fly one simulated ArduPlane-like vehicle (JSBSim) over MAVLink")
    veh.add_argument("--sysid", type=int, default=1)
    veh.add_argument("--airframe", default="disomp_uav")
    veh.add_argument("--home", default="-35.363261,149.165230,584", help="LAT,LON,ALT_M (AMSL) of home, where it air-starts")
    veh.add_argument("--heading-deg", type=float, default=0.0, help="start heading, compass degrees")
    veh.add_argument("--alt-agl-m", type=float, default=100.0, help="start altitude above home")
    veh.add_argument("--connect", default="udpout:127.0.0.1:14550",
                     help="udpout:HOST:PORT sends to a client; udpin:HOST:PORT waits for one")
    veh.add_argument("--speedup", type=float, default=1.0, help="virtual seconds per wall second")
    veh.add_argument("--duration-s", type=float, default=None, help="stop after this much virtual time")
    veh.set_defaults(func=_vehicle)

    rt = sub.add_parser("router", help="route MAVLink between vehicles, planners and ground stations, with a link model")
    rt.add_argument("--config", help="TOML file: [uav], [ground], seed, tlog_dir, [[endpoint]]")
    rt.add_argument("--udpin", action="append", default=[], metavar="NAME=HOST:PORT", help="wait for a client on its own port")
    rt.add_argument("--udpout", action="append", default=[], metavar="NAME=HOST:PORT", help="send to a fixed address")
    rt.add_argument("--tcp", action="append", default=[], metavar="NAME=HOST:PORT", help="TCP server; each client is a link")
    rt.add_argument("--onboard", action="append", default=[], metavar="NAME=SYSID", help="mark endpoint NAME as onboard UAV SYSID")
    rt.add_argument("--gcs-host", default="0.0.0.0", help="address of the ground station port 14550")
    rt.add_argument("--no-gcs", action="store_true", help="no ground station port")
    rt.add_argument("--tlog-dir", help="write one tlog per link and a merged one here")
    rt.add_argument("--seed", type=int, default=None)
    rt.add_argument("--duration-s", type=float, default=None)
    rt.set_defaults(func=_router)

    wd = sub.add_parser("world", help="the ground truth: targets, threats, sensing, strikes, ADSB_VEHICLE")
    wd.add_argument("--scenario", default="paper")
    wd.add_argument("--connect", default="udpout:127.0.0.1:14560", help="the world's link to the router")
    wd.add_argument("--uav-link", action="append", default=[], metavar="SYSID=URL",
                    help="send UAV SYSID's camera reports on a link of its own")
    wd.add_argument("--seed", type=int, default=0)
    wd.add_argument("--speedup", type=float, default=1.0)
    wd.add_argument("--duration-s", type=float, default=None)
    wd.set_defaults(func=_world)

    scn = sub.add_parser("scenario", help="list built-ins, print one as TOML, or document the fields")
    scn.add_argument("name", nargs="?", help="built-in name or TOML file to print")
    scn.add_argument("--fields", action="store_true", help="print the table of every field")
    scn.set_defaults(func=_scenario)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as exc:
        print(f"disomp: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"disomp: error: {exc.filename or ''}: {exc.strerror}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
