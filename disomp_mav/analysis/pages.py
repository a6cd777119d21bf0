"""The report's plots (matplotlib) and one self-contained ``report.html`` showing them all
with the tables: images inline as base64, no file or network needed to view it."""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

import numpy as np

from ..geodesy import LocalFrame
from .report import Analysis

__all__ = ["write_plots", "write_html", "PLOTS", "MISSION_PLOTS"]

PLOTS = ("map.png", "bank.png", "loss.png")      # always
MISSION_PLOTS = ("coverage.png", "targets.png")  # when the mission is known (targets: when the logs hold them)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_plots(a: Analysis, out: Path) -> list[Path]:
    """map.png (every UAV's track; with the mission: the area, threats and targets),
    bank.png (|roll| against the bank limit), loss.png (frames lost per source over the
    log's time) and, with the mission, coverage.png and targets.png (over mission time)."""
    plt = _plt()
    written = []
    tracks = {s: u for s, u in a.uavs.items() if u.fixes}
    fig, ax = plt.subplots(figsize=(7, 7), dpi=100)
    ms = a.mission
    if ms is not None:
        area = ms.scenario.area
        ax.add_patch(plt.Rectangle((0, 0), area.width_m / 1000.0, area.height_m / 1000.0, fill=False, ls="--", lw=0.8,
                                   color="0.4"))
        for t in ms.scenario.threat:
            ax.add_patch(plt.Circle((t.x_m / 1000.0, t.y_m / 1000.0), t.radius_m / 1000.0, color="tab:red", alpha=0.25, lw=0))
        frame = LocalFrame(area.origin_lat_deg, area.origin_lon_deg)
        for tid, xy in ms.targets.items():
            if len(xy):
                ax.plot(xy[:, 0] / 1000.0, xy[:, 1] / 1000.0, ":", lw=0.8, color="0.3")
                ax.plot(xy[-1, 0] / 1000.0, xy[-1, 1] / 1000.0, "s", ms=3, color="0.3")
        hit = [e for e in ms.events if e["kind"] == "destroyed"]
        for e in hit:
            xy = ms.targets.get(e["target"])
            if xy is not None and len(xy):
                ax.plot(xy[-1, 0] / 1000.0, xy[-1, 1] / 1000.0, "x", ms=9, mew=2, color="tab:red")
        title = f"tracks over scenario {ms.scenario.name!r} (red: threats; dotted: targets, x destroyed)"
    elif tracks:
        first = next(iter(tracks.values())).fixes[0]
        frame = LocalFrame(first[2], first[3])
        title = "tracks (from each UAV's first fix)"
    else:
        frame, title = None, "tracks"
    for sysid, u in tracks.items():
        xy = np.array([frame.to_local(lat, lon) for _, _, lat, lon, _ in u.fixes]) / 1000.0
        ax.plot(xy[:, 0], xy[:, 1], lw=0.9, label=f"UAV {sysid}")
        ax.plot(xy[0, 0], xy[0, 1], "o", ms=5, color=ax.lines[-1].get_color())
    if tracks:
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    written.append(_save(fig, out / "map.png", plt))

    if ms is not None:
        fig, ax = plt.subplots(figsize=(8, 3.5), dpi=100)
        t = [0.0] + [c["t_s"] for c in ms.curve]
        ax.plot(t, [0.0] + [100.0 * c["coverage"] for c in ms.curve], lw=1.2)
        ax.set_xlabel("mission time (s)")
        ax.set_ylabel("coverage (%)")
        ax.set_title("coverage: cells within R_S of a step position", fontsize=9)
        ax.grid(alpha=0.3)
        written.append(_save(fig, out / "coverage.png", plt))
        if a.report["mission"].get("events") is not None:
            fig, ax = plt.subplots(figsize=(8, 3.5), dpi=100)
            end = a.report["mission"]["window_s"][1] if a.report["mission"]["window_s"] else 0.0
            for kind, colour in (("detected", "tab:blue"), ("destroyed", "tab:red")):
                times = sorted(e["t_s"] for e in ms.events if e["kind"] == kind)
                ax.step([0.0] + times + [max([end] + times)], list(range(len(times) + 1)) + [len(times)], where="post",
                        lw=1.2, color=colour, label=f"targets {kind}")
            ax.set_xlabel("mission time (s)")
            ax.set_ylabel("targets")
            ax.yaxis.get_major_locator().set_params(integer=True)
            ax.set_title("targets detected and destroyed", fontsize=9)
            ax.legend(loc="best", fontsize=8)
            ax.grid(alpha=0.3)
            written.append(_save(fig, out / "targets.png", plt))

    fig, ax = plt.subplots(figsize=(8, 3.5), dpi=100)
    for sysid, u in a.uavs.items():
        pts = [(t, abs(r)) for t, r in u.roll_deg if t is not None]
        if pts:
            t, r = zip(*pts)
            ax.plot(t, r, lw=0.7, label=f"UAV {sysid}")
            limit = a.report["uavs"][str(sysid)]["bank_limit_deg"]
            if limit is not None:
                ax.axhline(limit, ls="--", lw=0.8, color=ax.lines[-1].get_color())
    ax.set_xlabel("vehicle time (s)")
    ax.set_ylabel("|bank| (deg)")
    limits = any(a.report["uavs"][str(sysid)]["bank_limit_deg"] is not None for sysid in a.uavs)
    ax.set_title("bank angle (dashed: the log's bank limit)" if limits else "bank angle (the log holds no bank limit)")
    if a.uavs:
        ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    written.append(_save(fig, out / "bank.png", plt))

    fig, ax = plt.subplots(figsize=(8, 3.5), dpi=100)
    t0 = min((st.first_us for sc in a.scans for st in sc.sources.values() if st.first_us is not None), default=0)
    said = {log["path"]: log["sources"] for log in a.report["logs"]}
    for sc in a.scans:
        for (sysid, compid), st in sorted(sc.sources.items()):
            rate = said.get(sc.path, {}).get(f"{sysid}:{compid}", {}).get("clock_rate", 1.0)  # on the vehicles' clock
            times = [t0] + [t for t, _ in st.losses] + [st.last_us or t0]
            lost = np.cumsum([0] + [n for _, n in st.losses] + [0])
            ax.step((np.array(times) - t0) / 1e6 * rate, lost, where="post", lw=0.8,
                    label=f"{sysid}:{compid}" + (f" ({Path(sc.path).name})" if len(a.scans) > 1 else ""))
    ax.set_xlabel("vehicle time from the log's start (s)")
    ax.set_ylabel("frames lost (cumulative)")
    ax.set_title("link loss from the MAVLink sequence numbers")
    if any(sc.sources for sc in a.scans):
        ax.legend(loc="best", fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    written.append(_save(fig, out / "loss.png", plt))
    return written


def _save(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _table(head: list[str], rows: list[list]) -> str:
    def cell(v):
        if isinstance(v, float):
            return f"{v:.3f}".rstrip("0").rstrip(".") if math.isfinite(v) else str(v)
        return "" if v is None else html.escape(str(v))

    out = ["<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    out += ["<tr>" + "".join(f"<td>{cell(v)}</td>" for v in r) + "</tr>" for r in rows]
    return "\n".join(out) + "</table>"


def write_html(a: Analysis, out: Path, images: list[Path]) -> Path:
    """report.html: the tables of report.json and the plots, in one file."""
    r = a.report
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>disomp analyze</title><style>",
             "body{font-family:sans-serif;margin:2em;max-width:70em} table{border-collapse:collapse;margin:1em 0}",
             "td,th{border:1px solid #bbb;padding:2px 8px;text-align:right} th{background:#eee} img{max-width:100%}",
             "</style></head><body><h1>Telemetry report</h1>",
             "<p>" + ", ".join(html.escape(f"{Path(log['path']).name}: {log['records']:,} records") for log in r["logs"]) + "</p>"]
    parts.append("<h2>UAVs</h2>")
    parts.append(_table(["sysid", "flight time (s)", "distance (km)", "max bank (deg)", "bank limit (deg)",
                         "airspeed (m/s)", "relative altitude (m)", "waypoints reached"],
                        [[s, u["flight_time_s"], u["distance_m"] / 1000.0, u["max_bank_deg"], u["bank_limit_deg"],
                          "" if not u["airspeed_mps"] else f"{u['airspeed_mps'][0]:.1f}-{u['airspeed_mps'][1]:.1f}",
                          "" if not u["alt_rel_m"] else f"{u['alt_rel_m'][0]:.1f}-{u['alt_rel_m'][1]:.1f}",
                          len(u["waypoints_reached"])] for s, u in r["uavs"].items()]))
    m = r["mission"]
    parts.append("<h2>Mission</h2>")
    parts.append(f"<p>Minimum separation: {m['min_separation_m']} m (3-D), {m['min_separation_horizontal_m']} m "
                 "(horizontal).</p>")
    if m.get("source") is not None:
        parts.append(f"<p>Scenario {html.escape(repr(m['scenario']))}, from {html.escape(m['scenario_from'])}.</p>")
        rows = [["coverage (%)", 100.0 * m["coverage"]], ["targets detected", m["targets_detected"]],
                ["targets destroyed", m["targets_destroyed"]], ["attack value", m["attack_value"]],
                ["min threat clearance (m)", m["min_threat_clearance_m"]],
                ["min border clearance (m)", m["min_border_clearance_m"]], ["max turn per step (deg)", m["max_turn_deg"]]]
        parts.append(_table(["measure", "value"], rows))
        if m["threats"]:
            parts.append(_table(["threat", "x (m)", "y (m)", "radius (m)", "clearance (m)"],
                                [[t["id"], t["x_m"], t["y_m"], t["radius_m"], t["clearance_m"]] for t in m["threats"]]))
        if m["events"]:
            parts.append(_table(["step", "t (s)", "UAV", "target", "what"],
                                [[e["step"], e["t_s"], e["uav"], e["target"], e["kind"]] for e in m["events"]]))
    for note in m.get("notes", []):
        parts.append(f"<p><em>{html.escape(note)}</em></p>")
    for s, u in r["uavs"].items():
        parts.append(f"<h3>UAV {html.escape(s)}: modes</h3>")
        parts.append(_table(["t (s)", "mode"], [[x["t_s"], x["mode"]] for x in u["modes"]]))
        if u["commands"]:
            parts.append(_table(["t (s)", "command", "from", "result"],
                                [[c["t_s"], c["command"], c["from"], c["result"]] for c in u["commands"]]))
        if u["statustext"]:
            parts.append("<details><summary>STATUSTEXT</summary>" + _table(
                ["t (s)", "severity", "text"], [[x["t_s"], x["severity"], x["text"]] for x in u["statustext"]]) + "</details>")
    parts.append("<h2>Sources</h2>")
    parts.append(_table(["log", "sysid:compid", "messages", "lost", "loss", "span (s)", "gaps over 1 s", "longest gap (s)",
                         "from (s)"],
                        [[Path(log["path"]).name, k, st["messages"], st["lost"], st["loss"], st["span_s"], st["gaps"],
                          st["longest_gap_s"], st["longest_gap_from_s"]]
                         for log in r["logs"] for k, st in log["sources"].items()]))
    damage = [(Path(log["path"]).name, d) for log in r["logs"] for d in log["damage"]]
    if damage:
        parts.append("<h2>Damage</h2>" + _table(["log", "offset", "bytes", "kind"],
                                                [[n, d["offset"], d["length"], d["kind"]] for n, d in damage]))
    parts.append("<h2>Plots</h2>")
    for img in images:
        data = base64.b64encode(img.read_bytes()).decode("ascii")
        parts.append(f"<p><img alt='{html.escape(img.name)}' src='data:image/png;base64,{data}'></p>")
    parts.append("</body></html>")
    path = out / "report.html"
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
