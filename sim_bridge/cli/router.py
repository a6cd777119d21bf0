"""``disomp router``: MAVLink between vehicles, planners and ground stations, with a link model."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

from .common import add_clock_args, name_address, name_sysid, positive_float, seed_int, shared_pacer


def add_parser(sub) -> None:
    p = sub.add_parser("router", help="route MAVLink between vehicles, planners and ground stations, with a link model")
    p.add_argument("--config", help="TOML file: [uav], [ground], seed, tlog_dir, [[endpoint]]")
    p.add_argument("--udpin", action="append", type=name_address, default=[], metavar="NAME=HOST:PORT", help="wait for a client on its own port")
    p.add_argument("--udpout", action="append", type=name_address, default=[], metavar="NAME=HOST:PORT", help="send to a fixed address")
    p.add_argument("--tcp", action="append", type=name_address, default=[], metavar="NAME=HOST:PORT", help="TCP server; each client is a link")
    p.add_argument("--onboard", action="append", type=name_sysid, default=[], metavar="NAME=SYSID", help="mark endpoint NAME as onboard UAV SYSID")
    p.add_argument("--gcs-host", default="0.0.0.0", help="address of the ground station port 14550")
    p.add_argument("--no-gcs", action="store_true", help="no ground station port")
    p.add_argument("--tlog-dir", help="write one tlog per link and a merged one here")
    p.add_argument("--seed", type=seed_int, default=None, help="the link model's random seed (default: a new one each start)")
    p.add_argument("--duration-s", type=positive_float, default=None, help="stop after this many wall seconds (default: when stopped)")
    p.add_argument("--ports-file", help="once bound, write each endpoint's local port here (JSON)")
    p.add_argument("--stats-file", help="at exit, write each link's statistics here (JSON)")
    add_clock_args(p)
    p.set_defaults(func=main)


def main(args) -> int:
    import dataclasses

    from ..drivers import ConfigError, Endpoint, RouterServer, check_endpoints, config_from_dict, load_config

    cfg = load_config(args.config) if args.config else config_from_dict({})
    eps = list(cfg.endpoints)
    owners = dict(args.onboard)
    if len(owners) < len(args.onboard):
        raise ConfigError("--onboard: an endpoint given twice")
    for flag, mode in (("udpin", "udpin"), ("udpout", "udpout"), ("tcp", "tcpin")):
        for name, addr in getattr(args, flag):
            kind = "onboard" if name in owners else "ground"
            eps.append(Endpoint(name, f"{mode}:{addr}", kind, owners.get(name)))
    missing = sorted(set(owners) - {e.name for e in eps})
    if missing:
        raise ConfigError(f"--onboard: no endpoint named {missing[0]!r}")
    check_endpoints(eps, where="endpoint")
    if not args.no_gcs and not any(e.name == "gcs" for e in eps):
        eps.append(Endpoint("gcs", f"udpin:{args.gcs_host}:14550"))
    cfg = dataclasses.replace(cfg, endpoints=tuple(eps), seed=cfg.seed if args.seed is None else args.seed,
                              tlog_dir=args.tlog_dir or cfg.tlog_dir)
    # on a launcher's clock (or sped up), tlogs are stamped in virtual time, from the virtual epoch
    virtual = args.wall_origin is not None or args.wall_origin_file is not None or args.speedup != 1.0
    server = RouterServer(cfg, virtual_time=virtual)
    if args.ports_file:
        ports = {e.name: server.port_of(e.name) for e in cfg.endpoints if _bound(server, e.name)}
        tmp = Path(args.ports_file + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(ports))
        os.replace(tmp, args.ports_file)
    if virtual:
        server.use_clock(shared_pacer(args, "router"))
    print("router: " + ", ".join(f"{e.name}={e.url}" + (f" (UAV {e.owner})" if e.owner else "") for e in cfg.endpoints)
          + (f"; tlogs in {cfg.tlog_dir}" if cfg.tlog_dir else ""), flush=True)
    signal.signal(signal.SIGUSR1, lambda *_: print(server.stats_table(), flush=True))
    try:
        server.run(seconds=args.duration_s)
    except KeyboardInterrupt:
        pass
    finally:
        print(server.stats_table(), flush=True)
        if args.stats_file:
            stats = {name: {**dataclasses.asdict(st), "drops": st.drops} for name, st in server.router.stats().items()}
            Path(args.stats_file).write_text(json.dumps(stats, indent=1))
        server.close()
    return 0


def _bound(server, name: str) -> bool:
    try:
        server.port_of(name)
    except KeyError:
        return False
    return True
