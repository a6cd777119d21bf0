"""``disomp export``: a run's paths as missions (WPL, ``.plan``) and maps (GeoJSON, KML)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import UserError, nonnegative_float, positive_float, sysid

FORMATS = ("wpl", "plan", "geojson", "kml")
_SUFFIX = {"wpl": ".waypoints", "plan": ".plan", "geojson": ".geojson", "kml": ".kml"}


def uav_choice(text: str):
    """A UAV's sysid, or 'all'."""
    return "all" if text.strip().lower() == "all" else sysid(text)


uav_choice.admits = "a sysid 1..250, or all"


def add_mission_args(p: argparse.ArgumentParser) -> None:
    """How paths become missions: the flags ``export`` and ``plan`` share."""
    p.add_argument("--tolerance-m", type=nonnegative_float, default=None,
                   help="largest distance of the flown path from the waypoints' legs (default: a fifth of the "
                        "scenario's turn radius, 52 m on paper, about the aircraft's own tracking error)")
    p.add_argument("--alt-m", type=positive_float, default=None, help="altitude above home (default: the scenario's cruise_alt_m)")
    p.add_argument("--acceptance-m", type=nonnegative_float, default=0.0,
                   help="each waypoint's acceptance radius (NAV_WAYPOINT param2; default 0: the autopilot's WP_RADIUS)")
    p.add_argument("--speed-mps", type=positive_float, default=None,
                   help="airspeed, as a DO_CHANGE_SPEED first item (default: the run's SITL airspeed, else the "
                        "airframe's cruise airspeed)")
    p.add_argument("--airframe", default="disomp_uav", help="whose cruise airspeed is the default speed")
    p.add_argument("--at-end", choices=("loiter", "rtl", "none"), default="loiter",
                   help="after the last waypoint: circle it (NAV_LOITER_UNLIM), return home, or nothing (ArduPlane: RTL)")
    p.add_argument("--firmware", choices=("ardupilot", "px4"), default="ardupilot", help="the autopilot the .plan is for")


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="a run's paths as missions (QGC WPL 110, QGroundControl .plan) or maps (GeoJSON, KML)")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (disomp run, sitl or plan)")
    p.add_argument("--uav", type=uav_choice, default="all", help="one UAV by sysid, or all (a mission file per UAV, named with _uavN; a map holds them all)")
    p.add_argument("--format", choices=FORMATS, default=None, help="default: from the --out suffix")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="the file; a mission of each UAV (wpl, plan, --uav all) goes to FILE with _uavN before the suffix")
    add_mission_args(p)
    p.set_defaults(func=main)


def mission_options(args, run):
    """ExportOptions from the flags, the speed defaulting to the run's or the airframe's."""
    from disomp_mav.export.mission import ExportOptions
    from vehicles.fdm import AIRFRAMES

    speed = args.speed_mps
    if speed is None:
        sitl = run.summary.get("sitl") if isinstance(run.summary.get("sitl"), dict) else {}
        if isinstance(sitl.get("airspeed_mps"), (int, float)) and sitl["airspeed_mps"] > 0:
            speed = float(sitl["airspeed_mps"])
        elif args.airframe in AIRFRAMES:
            speed = AIRFRAMES[args.airframe].cruise_airspeed_mps
        else:
            raise UserError(f"--airframe: unknown airframe {args.airframe!r} (known: {', '.join(AIRFRAMES)})")
    return ExportOptions(tolerance_m=args.tolerance_m, alt_m=args.alt_m, acceptance_m=args.acceptance_m, speed_mps=speed,
                         at_end=args.at_end, firmware=args.firmware)


def per_uav_path(out: Path, uav: int, many: bool) -> Path:
    return out.with_name(f"{out.stem}_uav{uav}{out.suffix}") if many else out


def export_run(run, uavs: list[int], fmt: str, out: Path, opts, say=print, per_uav: bool = True) -> list[Path]:
    """Write ``fmt`` for ``uavs`` of ``run`` to ``out``: for missions one file per UAV, named
    with ``_uavN`` unless ``per_uav`` is False (one UAV asked for by name)."""
    from disomp_mav.export.geo import run_geojson, run_kml
    from disomp_mav.export.mission import uav_mission, write_plan, write_wpl
    from disomp_mav.turn import roll_limit_line

    written = []
    waypoints = {}
    m = run.scenario.uav_model
    for uav in uavs:
        mission, thinned, kept = uav_mission(run, uav, opts)
        waypoints[uav] = kept
        if fmt in ("wpl", "plan"):
            path = per_uav_path(out, uav, per_uav)
            (write_wpl if fmt == "wpl" else write_plan)(mission, path)
            written.append(path)
            say(f"UAV {uav}: {len(run.paths[uav])} path points -> {len(thinned.keep)} waypoints (within "
                f"{thinned.max_cross_track_m:.1f} m of the path"
                + ("" if thinned.corners_fit else "; some corners of the path itself are sharper than the turn limit")
                + f"), {len(mission.fence)} fence circles, {len(mission.rally)} rally points"
                + (f"; {roll_limit_line(m.step_m, m.max_turn_deg, opts.speed_mps)}" if opts.speed_mps else "")
                + f" -> {path}")
    if fmt in ("geojson", "kml"):
        sub = type(run)(run.scenario, run.summary, {u: run.paths[u] for u in uavs}, run.targets, run.events)
        out.write_text((run_geojson if fmt == "geojson" else run_kml)(sub, waypoints), encoding="utf-8")
        written.append(out)
        say(f"{len(uavs)} UAV paths and waypoints, {len(run.scenario.threat)} threats, {len(run.targets)} target tracks, "
            f"{len(run.events)} events -> {out}")
    return written


def main(args) -> int:
    from disomp_mav.export.run_dir import RunDirError, load_run

    try:
        run = load_run(args.run_dir)
    except RunDirError as exc:
        raise UserError(str(exc)) from None
    out = Path(args.out)
    fmt = args.format or next((f for f, s in _SUFFIX.items() if out.suffix.lower() == s), None)
    if fmt is None and out.suffix.lower() in (".txt", ".wpl"):
        fmt = "wpl"
    if fmt is None:
        raise UserError(f"--format: give wpl, plan, geojson or kml (the suffix {out.suffix or '(none)'!r} says none of them)")
    if args.uav != "all" and args.uav not in run.paths:
        raise UserError(f"--uav: the run has no UAV {args.uav} (its UAVs: {', '.join(map(str, run.uavs))})")
    uavs = run.uavs if args.uav == "all" else [args.uav]
    if out.parent and not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    export_run(run, uavs, fmt, out, mission_options(args, run), per_uav=args.uav == "all")
    return 0

