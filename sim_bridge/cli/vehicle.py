"""``disomp vehicle``: one simulated ArduPlane-like vehicle (JSBSim) over MAVLink."""

from __future__ import annotations

import argparse
import time

from .common import (URL_HELP, UserError, add_clock_args, finite_float, gcs_sysid, home, name_value, nonnegative_float,
                     positive_float, shared_pacer, sysid, url)

__all__ = ["add_parser", "main"]


def compass_heading(compass_deg: float | None, from_east_deg: float | None) -> float:
    """The start heading in compass degrees [0, 360), from whichever convention was given."""
    if from_east_deg is not None:
        return (90.0 - from_east_deg) % 360.0
    return (compass_deg or 0.0) % 360.0


def add_parser(sub) -> None:
    p = sub.add_parser("vehicle", help="fly one simulated ArduPlane-like vehicle (JSBSim) over MAVLink")
    p.add_argument("--sysid", type=sysid, default=1, help="its MAVLink system id (the UAV it flies)")
    p.add_argument("--airframe", default="disomp_uav", help="the JSBSim airframe flown (vehicles/airframes/NAME)")
    p.add_argument("--home", type=home, default="-35.363261,149.165230,584", help="LAT,LON,ALT_M (AMSL) of home, where it air-starts")
    head = p.add_mutually_exclusive_group()
    head.add_argument("--heading-deg", type=finite_float, default=None,
                      help="start heading in compass degrees, as every command takes a heading (0 north, 90 east; "
                           "default 0)")
    head.add_argument("--heading-from-east-deg", type=finite_float, default=None, metavar="DEG",
                      help="start heading in the scenario files' convention instead: degrees counter-clockwise from "
                           "east (0 east, 90 north)")
    p.add_argument("--alt-agl-m", type=positive_float, default=100.0, help="start altitude above home")
    p.add_argument("--connect", type=url, default="udpout:127.0.0.1:14550", help=URL_HELP)
    p.add_argument("--gcs-sysid", type=gcs_sysid, default=None,
                   help="the ground station's sysid (MAV_GCS_SYSID, default 255; MAVSDK's is 245): with --param MAV_OPTIONS=1 "
                        "only it and the vehicle's own system may command; by default, as ArduPlane, anyone may")
    p.add_argument("--signing-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing with this secret key (32 bytes, or 64 hex digits): frames sent are signed, "
                        "and only rightly signed ones are heard (SETUP_SIGNING from the ground station changes the key)")
    p.add_argument("--param", action="append", type=name_value, default=[], metavar="NAME=VALUE",
                   help="set an ArduPlane parameter at start (e.g. ROLL_LIMIT_DEG=12.3), as a SITL defaults file does")
    p.add_argument("--param-names", choices=("4.8", "4.5"), default="4.8",
                   help="the ArduPlane version whose parameter names it presents: 4.8 (MAV_SYSID, MAV_GCS_SYSID, "
                        "MAV_OPTIONS, MAV1_*) or 4.5 (SYSID_THISMAV, SYSID_MYGCS, SYSID_ENFORCE, SR0_*)")
    add_clock_args(p)
    p.add_argument("--start-s", type=nonnegative_float, default=0.0, help=argparse.SUPPRESS)  # its mission start time
    p.add_argument("--duration-s", type=positive_float, default=None, help="stop after this much flight time")
    p.set_defaults(func=main)


def main(args) -> int:
    from disomp_mav.mavlink.links import open_link
    from disomp_mav.mavlink.url import parse_url
    from vehicles.drivers import run_realtime
    from vehicles.fdm import AIRFRAMES
    from vehicles.mavlink_face import VehicleMavlink
    from vehicles.params import NAMES_45, PARAM_DEFAULTS
    from vehicles.vehicle import Vehicle

    if args.airframe not in AIRFRAMES:
        raise UserError(f"--airframe: unknown airframe {args.airframe!r} (known: {', '.join(AIRFRAMES)})")
    lat, lon, alt = args.home
    params = dict(args.param)
    if args.gcs_sysid is not None:
        params["MAV_GCS_SYSID"] = args.gcs_sysid
    from_45 = {old: new for new, old in NAMES_45.items() if old}
    params = {(from_45.get(n, n) if args.param_names == "4.5" else n): v for n, v in params.items()}
    for name in params:
        if name not in PARAM_DEFAULTS:
            raise UserError(f"--param: unknown parameter {name!r} (known: {', '.join(PARAM_DEFAULTS)})")
    heading = compass_heading(args.heading_deg, args.heading_from_east_deg)
    vehicle = Vehicle.air_start(args.sysid, args.airframe, lat, lon, alt, heading, args.alt_agl_m)
    for name, value in params.items():
        vehicle.params.set(name, value)  # finite (checked by its type): held as ArduPlane holds it
        if not vehicle.params.flies_as_held(name):
            lo, hi = PARAM_DEFAULTS[name][1:]
            print(f"vehicle {args.sysid}: {name} {vehicle.params.held(name):g} is held, and flown as "
                  f"{vehicle.params[name]:g} (this vehicle flies {lo:g}..{hi:g}, airspeeds in order)", flush=True)
    key = None
    if args.signing_key is not None:
        from disomp_mav.mavlink.signing import read_key

        try:
            key = read_key(args.signing_key)
        except ValueError as exc:
            raise UserError(f"--signing-key: {exc}") from None
    # its clock (SYSTEM_TIME, signing timestamps) starts at the wall clock, as ArduPilot's GPS time does
    face = VehicleMavlink(vehicle, boot_s=args.start_s, signing_key=key,
                          epoch_us=time.time() * 1e6 - args.start_s * 1e6, param_names=args.param_names)
    link = open_link(args.connect, udp_peers="recent")  # a vehicle serves every ground station that talks to it
    where = args.connect
    u = parse_url(args.connect)
    if u.listens and u.port == 0:  # say which port it took, for whoever connects to it
        where = f"{u.kind}:{u.host}:{link.local_port}"

    told: set[int] = set()

    def report(v):
        for refused in sorted(set(face.stats.refused_sysids) - told):  # once per sysid, so a user sees why
            told.add(refused)
            print(f"vehicle {v.sysid}: ignoring frames from sysid {refused}: only MAV_GCS_SYSID "
                  f"{v.params['MAV_GCS_SYSID']:g} and its own system may command (--gcs-sysid {refused}, "
                  "or --param MAV_OPTIONS=0)", flush=True)
        s = v.state
        print(f"t {s.t_s:7.1f} s  sysid {v.sysid}  {v.mode.name:<6} {s.lat_deg:.7f},{s.lon_deg:.7f}  alt {s.alt_m - v.home[2]:6.1f} m  "
              f"heading {s.yaw_deg:5.1f}  airspeed {s.airspeed_mps:4.1f} m/s", flush=True)

    print(f"vehicle {args.sysid} ({args.airframe}) air-started at {lat:.7f},{lon:.7f}, {args.alt_agl_m:g} m above "
          f"{alt:g} m, heading {heading:g} (compass); MAVLink on {where}, x{args.speedup:g} real time; "
          + (f"commands from sysid {vehicle.params['MAV_GCS_SYSID']:g} and its own" if int(vehicle.params.held("MAV_OPTIONS")) & 1
             else "commands from any sysid") + ("; MAVLink 2 signing on" if key is not None else "")
          + (f"; {', '.join(f'{k}={v:g}' for k, v in params.items())}" if params else ""), flush=True)
    try:
        pacer = shared_pacer(args, f"vehicle {args.sysid}")
        run_realtime(vehicle, face, link, seconds=args.duration_s, report=report, pacer=pacer, t_offset_s=args.start_s)
    except KeyboardInterrupt:
        pass
    finally:
        link.close()
        st = face.stats
        refused = f", ignored {st.refused} from other systems" if st.refused else ""
        print(f"vehicle {args.sysid}: received {st.received}, sent {st.sent}, dropped {st.bad} corrupt and {st.unknown} "
              f"unknown frames{refused}", flush=True)
    return 0
