"""``disomp analyze``: what telemetry and flight logs say, per vehicle, per link and for the mission."""

from __future__ import annotations

import sys
from pathlib import Path

from .common import UserError


def add_parser(sub) -> None:
    p = sub.add_parser("analyze", help="report on telemetry and flight logs (tlogs, ArduPilot DataFlash .bin/.log, "
                                        "PX4 ULog): per vehicle, per source, the mission")
    p.add_argument("logs", nargs="+", metavar="LOG", help="tlog, DataFlash (.bin, .log) or ULog (.ulg) files, any mix")
    p.add_argument("--scenario", metavar="NAME|FILE", default=None,
                   help="the mission's scenario, for coverage, threat clearance and targets (default: the run folder's "
                        "scenario.toml beside the log, or the one the log's DISOMP_MISSION names)")
    p.add_argument("--out", required=True, metavar="DIR", help="report.json, the CSV tables, the plots and report.html go here")
    p.add_argument("--no-plot", action="store_true", help="skip the plots and report.html")
    p.set_defaults(func=main)


def write_tables(report: dict, out: Path) -> list[Path]:
    """uavs.csv (one row per UAV), modes.csv, waypoints.csv and sources.csv."""
    import csv

    written = []

    def table(name: str, columns: list[str], rows) -> None:
        path = out / name
        with path.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(columns)
            w.writerows(rows)
        written.append(path)

    cols = ["uav", "flight_time_s", "in_air_time_s", "armed_time_s", "log_span_s", "distance_m", "max_bank_deg",
            "bank_limit_deg", "max_turn_rate_deg_s", "alt_rel_min_m", "alt_rel_max_m", "airspeed_min_mps", "airspeed_max_mps"]
    rows = []
    for sysid, u in report["uavs"].items():
        alt, spd = u["alt_rel_m"] or [None, None], u["airspeed_mps"] or [None, None]
        rows.append([sysid, u["flight_time_s"], u["in_air_time_s"], u["armed_time_s"], u["log_span_s"], u["distance_m"],
                     u["max_bank_deg"], u["bank_limit_deg"], u["max_turn_rate_deg_s"], alt[0], alt[1], spd[0], spd[1]])
    table("uavs.csv", cols, rows)
    table("modes.csv", ["sysid", "t_s", "mode"],
          [[s, m["t_s"], m["mode"]] for s, u in report["uavs"].items() for m in u["modes"]])
    table("waypoints.csv", ["sysid", "t_s", "seq"],
          [[s, r["t_s"], r["seq"]] for s, u in report["uavs"].items() for r in u["waypoints_reached"]])
    table("sources.csv", ["log", "source", "messages", "lost", "loss", "span_s", "gaps", "longest_gap_s", "longest_gap_from_s"],
          [[log["path"], key, st["messages"], st["lost"], st["loss"], st["span_s"], st["gaps"], st["longest_gap_s"],
            st["longest_gap_from_s"]]
           for log in report["logs"] for key, st in log["sources"].items()])
    m = report["mission"]
    if m.get("coverage_curve") is not None:
        table("coverage.csv", ["step", "t_s", "coverage"], [[c["step"], c["t_s"], c["coverage"]] for c in m["coverage_curve"]])
        table("threats.csv", ["threat", "x_m", "y_m", "radius_m", "clearance_m"],
              [[t["id"], t["x_m"], t["y_m"], t["radius_m"], t["clearance_m"]] for t in m["threats"]])
    if m.get("events") is not None:
        table("events.csv", ["step", "t_s", "uav", "target", "kind"],
              [[e["step"], e["t_s"], e["uav"], e["target"], e["kind"]] for e in m["events"]])
    return written


def main(args) -> int:
    from disomp_mav.analysis.mission import AnalysisError
    from disomp_mav.analysis.report import analyze
    from disomp_mav.outputs import write_json
    from disomp_mav.scenario import ScenarioError, load_scenario

    from disomp_mav.analysis.formats import LogFormatError, sniff

    for log in args.logs:
        p = Path(log)
        if not p.is_file():
            if p.is_dir() and (p / "tlogs" / "merged.tlog").is_file():
                raise UserError(f"{log}: a run folder; its log is {p / 'tlogs' / 'merged.tlog'}")
            raise UserError(f"{log}: no such file" if not p.exists() else f"{log}: not a file")
        try:
            sniff(p)
        except LogFormatError as e:
            raise UserError(str(e)) from None
        except OSError as e:
            raise UserError(f"{log}: cannot be read: {e.strerror or e}") from None
    scenario = None
    if args.scenario is not None:
        try:
            scenario = load_scenario(args.scenario)
        except ScenarioError as e:
            raise UserError(f"--scenario: {e}") from None
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=sum(Path(p).stat().st_size for p in args.logs), unit="B", unit_scale=True, desc="analyze",
                   file=sys.stderr, leave=False)
    prev = [0]

    def progress(n):  # bytes read of the current log; the bar counts those of all of them
        if bar is not None:
            bar.update(n - prev[0] if n >= prev[0] else n)
        prev[0] = n

    try:
        analysis = analyze(args.logs, progress=progress, scenario=scenario, scenario_as=args.scenario)
    except AnalysisError as e:
        raise UserError(str(e)) from None
    finally:
        if bar is not None:
            bar.close()
    report = analysis.report
    write_json(out / "report.json", report)
    write_tables(report, out)
    if not args.no_plot:
        from disomp_mav.analysis.pages import write_html, write_plots

        write_html(analysis, out, write_plots(analysis, out))
    for log in report["logs"]:
        for d in log["damage"]:
            if d["kind"] == "truncated":
                print(f"analyze: {log['path']}: the log ends inside a record (its last {d['length']} bytes, from offset "
                      f"{d['offset']})", file=sys.stderr)
            else:
                print(f"analyze: {log['path']}: {d['length']} bytes at offset {d['offset']} are no record (corrupt); "
                      "read on past them", file=sys.stderr)
        for note in log.get("notes", []):
            print(f"analyze: {log['path']}: {note}", file=sys.stderr)
    for sysid, u in report["uavs"].items():
        modes = " -> ".join(m["mode"] for m in u["modes"])
        print(f"UAV {sysid}: {u['flight_time_s']:.1f} s in the air of {u['log_span_s']:.1f} s of its clock, "
              f"{u['distance_m'] / 1000:.2f} km, max bank {u['max_bank_deg']} deg, {len(u['waypoints_reached'])} "
              f"waypoints reached; {modes}")
    for key, st in report["sources"].items():
        print(f"source {key}: {st['messages']} messages, {st['lost']} lost")
    m = report["mission"]
    if m.get("source") is not None:
        said = [f"mission {m['scenario']!r} (from {m['scenario_from']}): coverage {100 * m['coverage']:.2f}%"]
        if m["targets_destroyed"] is not None:
            said.append(f"{m['targets_destroyed']} targets destroyed, {m['targets_detected']} detected")
        said.append(f"min separation {m['min_separation_horizontal_m']} m horizontal, {m['min_separation_m']} m 3-D")
        clear = m["min_threat_clearance_m"]
        said.append("no threat in the scenario" if clear is None and not m.get("threats") else
                    f"min threat clearance {clear} m")
        print(", ".join(said))
    for note in m.get("notes", []):
        print(f"analyze: {note}", file=sys.stderr)
    print(f"-> {out}")
    return 0
