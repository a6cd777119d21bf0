"""Two real PX4 SIH airplanes flown by the planner: ``disomp fly --launch-px4`` on a scenario,
then its figures from the run's own files, and a map of the planned steps against the flown
tracks.

    python benchmarks/px4_fly.py [--px4 DIR] [--steps 30] [--speedup 5] [--out runs/px4-fly]
                                 [--figure docs/results/px4-fly-paper.png]

Prints each UAV's modes, largest bank, the turn per step, separation and border clearance
against the scenario's limits, the cross-track error, and whether any guided point was
refused. The planned steps are ``decisions.csv`` (each decision's pose to its step's end);
the flown tracks are each vehicle's GLOBAL_POSITION_INT in its tlog. Needs PX4 SITL
(``--px4`` or ``DISOMP_PX4``).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path


def flown_tracks(out: Path, frame) -> dict[int, list[tuple[float, float]]]:
    """sysid -> (x east, y north) metres of every GLOBAL_POSITION_INT its tlog holds."""
    from pymavlink import mavutil

    tracks = {}
    for tlog in sorted((out / "tlogs").glob("vehicle*.tlog")):
        uav = int(tlog.stem.removeprefix("vehicle"))
        log = mavutil.mavlink_connection(str(tlog))
        pts = []
        while (m := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
            if m.get_srcSystem() == uav and m.get_srcComponent() == 1:
                pts.append(frame.to_local(m.lat / 1e7, m.lon / 1e7))
        log.close()
        tracks[uav] = pts
    return tracks


def planned_steps(out: Path) -> dict[int, list[tuple[float, float, float, float]]]:
    """sysid -> (x, y) of each decision's pose and (x, y) of its step's end."""
    steps: dict[int, list] = {}
    with open(out / "decisions.csv") as f:
        for r in csv.DictReader(f):
            steps.setdefault(int(r["uav"]), []).append((float(r["x_m"]), float(r["y_m"]), float(r["to_x_m"]),
                                                        float(r["to_y_m"])))
    return steps


def draw(out: Path, figure: Path, scenario, summary: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from disomp_mav.geodesy import LocalFrame

    a = scenario.area
    tracks = flown_tracks(out, LocalFrame(a.origin_lat_deg, a.origin_lon_deg))
    plan = planned_steps(out)
    fig, ax = plt.subplots(figsize=(7, 7))
    xs, ys = [], []
    for k, (uav, pts) in enumerate(sorted(tracks.items())):
        colour = f"C{k}"
        ax.plot([p[0] for p in pts], [p[1] for p in pts], color=colour, lw=1.4, label=f"UAV {uav} flown (PX4)")
        for i, (x0, y0, x1, y1) in enumerate(plan.get(uav, [])):
            ax.plot([x0, x1], [y0, y1], color="k", lw=0.8, ls="--", alpha=0.7,
                    label="planned steps (decision pose to step end)" if k == 0 and i == 0 else None)
            ax.plot([x1], [y1], "o", color=colour, ms=2.5)
            xs += [x0, x1]
            ys += [y0, y1]
        xs += [p[0] for p in pts]
        ys += [p[1] for p in pts]
    pad = 300.0
    ax.set_xlim(min(xs) - pad, max(xs) + pad)
    ax.set_ylim(min(ys) - pad, max(ys) + pad)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ct = summary["sitl"]["cross_track_m"]
    ax.set_title(f"{scenario.name} / {summary['planner']}: two PX4 SIH airplanes in Hold, {summary['steps']} steps\n"
                 f"cross-track median {ct['median']:g} m, largest turn per step {summary['max_turn_deg']:.1f} deg "
                 f"(limit {scenario.uav_model.max_turn_deg:g})", fontsize=10)
    ax.legend(loc="best", fontsize=8)
    figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    from disomp_mav.scenario import load_scenario
    from sim_bridge.px4 import px4_mode

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--px4", default=None)
    p.add_argument("--scenario", default="paper")
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--speedup", type=float, default=5.0)
    p.add_argument("--out", default="runs/px4-fly")
    p.add_argument("--figure", default="docs/results/px4-fly-paper.png")
    args = p.parse_args(argv)
    out = Path(args.out)
    argv = [sys.executable, "-m", "sim_bridge.cli", "fly", "--launch-px4", "--scenario", args.scenario,
            "--planner", "disomp+", "--steps", str(args.steps), "--speedup", str(args.speedup), "--out", str(out),
            "--no-plot"] + (["--px4", args.px4] if args.px4 else [])
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0:
        print(done.stdout[-2000:] + done.stderr[-2000:], file=sys.stderr)
        return done.returncode
    said = done.stdout
    s = json.loads((out / "summary.json").read_text())
    sc = load_scenario(str(out / "scenario.toml"))
    m = sc.uav_model
    print(f"{sc.name}, {s['steps']} steps at x{args.speedup:g}, {s['sitl']['airspeed_mps']:g} m/s")
    for uav, v in s["sitl"]["vehicles"].items():
        modes = sorted({px4_mode(c) for c in v["modes"]})
        print(f"UAV {uav}: modes {modes}, largest bank {v['max_bank_deg']:.1f} deg "
              f"(FW_R_LIM {s['roll_limit_deg'][uav]:g}, NPFG_PERIOD {s['guidance_period_s'][uav]:g} s)")
    print(f"largest turn per step {s['max_turn_deg']:.2f} deg (limit {m.max_turn_deg:g})")
    print(f"smallest separation {s['min_separation_m']:.0f} m (limit {m.min_separation_m:g}), "
          f"border clearance {s['min_border_clearance_m']:.0f} m")
    ct = s["sitl"]["cross_track_m"]
    print(f"cross-track error median / p95 / max {ct['median']:g} / {ct['p95']:g} / {ct['max']:g} m")
    print(f"guided points refused: {said.count('refused')}, steps skipped: {said.count('skipped')}")
    draw(out, Path(args.figure), sc, s)
    print(f"-> {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
