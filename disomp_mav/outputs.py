"""Run outputs (DESIGN.md section 7): summary.json, trajectory.csv and a plot like Fig. 7."""

from __future__ import annotations

import csv
import errno
import json
import os
from pathlib import Path

from .kinematic import RunResult

__all__ = ["write_run", "write_record", "write_trajectory", "plot_run", "write_json", "prepare_out", "RUN_FILES",
           "RECORD_FILES"]

TRAJECTORY_COLUMNS = ["step", "t_s", "uav", "x_m", "y_m", "heading_deg"]


def write_json(path: Path, data: dict) -> None:
    """Write JSON atomically: a reader never sees half a file, a crash leaves the old one."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


# Files a run of ours writes in its folder; a new run removes those it will not write itself,
# so no other run's file is left beside its own.
RUN_FILES = ("summary.json", "trajectory.csv", "targets.csv", "scenario.toml", "decisions.csv", "mission.png", "sitl.log",
             "campaign.json")
RECORD_FILES = ("summary.json", "trajectory.csv", "targets.csv", "scenario.toml")  # what every run writes


def prepare_out(out_dir: str | Path, writes: tuple[str, ...]) -> Path:
    """Make ``out_dir`` ready before the work: created, writable (checked by writing a file),
    and without the files of an earlier run that this one will not write (``writes``).
    Raises OSError naming the folder when it cannot be used."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "exists and is not a folder", str(out))
    out.mkdir(parents=True, exist_ok=True)
    probe = out / f".write-test-{os.getpid()}"
    probe.write_bytes(b"")
    probe.unlink()
    for name in RUN_FILES:
        if name not in writes and (out / name).is_file():
            (out / name).unlink()
    return out


def write_run(result: RunResult, out_dir: str | Path, plot: bool = True) -> Path:
    """Write summary.json, trajectory.csv, targets.csv, scenario.toml and (unless ``plot``
    is False) mission.png."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_record(result, out)
    if plot:
        plot_run(result, out / "mission.png")
    return out


def write_record(result: RunResult, out: Path) -> None:
    """What every run writes, kinematic or SITL: summary.json, trajectory.csv, targets.csv
    (each target's position at each step it was alive), every ``t_s`` in simulated seconds from
    the start of step 0, and scenario.toml (the scenario flown,
    whole, so that the run can be read back and exported without its source file)."""
    from .scenario import scenario_to_toml

    write_json(out / "summary.json", result.summary)
    write_trajectory(out / "trajectory.csv", result.trajectory)
    step_s = result.step_s or result.scenario.uav_model.step_s
    tmp = out / "targets.csv.tmp"
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["step", "t_s", "target", "x_m", "y_m"])
        for tid, path in sorted(result.target_paths.items()):
            for k, (x, y) in enumerate(path):
                w.writerow([k, f"{k * step_s:.3f}", tid, f"{x:.3f}", f"{y:.3f}"])
    os.replace(tmp, out / "targets.csv")
    tmp = out / "scenario.toml.tmp"
    tmp.write_text(scenario_to_toml(result.scenario), encoding="utf-8")
    os.replace(tmp, out / "scenario.toml")


def write_trajectory(path: Path, rows) -> None:
    """trajectory.csv: one row per UAV per step (``t_s``: simulated seconds from step 0)."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(TRAJECTORY_COLUMNS)
        for r in sorted(rows, key=lambda r: (r.step, r.uav)):
            w.writerow([r.step, f"{r.t_s:.3f}", r.uav, f"{r.x_m:.3f}", f"{r.y_m:.3f}", f"{r.heading_deg:.4f}"])
    os.replace(tmp, path)


def plot_run(result: RunResult, path: str | Path) -> None:
    """The area, threats, UAV paths, target start (open) and end (solid), their tracks (dotted),
    destroyed targets (star); a legend for each kind of mark."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    sc = result.scenario
    km = 1000.0
    fig, ax = plt.subplots(figsize=(7.5, 7.5), dpi=110)
    for t in sc.threat:
        ax.add_patch(Circle((t.x_m / km, t.y_m / km), t.radius_m / km, color="tab:red", alpha=0.18, lw=0))
        ax.add_patch(Circle((t.x_m / km, t.y_m / km), t.radius_m / km, fill=False, color="tab:red", lw=1.2))
        ax.text(t.x_m / km, t.y_m / km, f"threat {t.id}", color="tab:red", ha="center", va="center", fontsize=8)
    paths: dict[int, list[tuple[float, float]]] = {}
    if result.tracks:
        for uav, tr in result.tracks.items():
            paths[uav] = list(zip(tr.x_m / km, tr.y_m / km))
    else:
        for r in result.trajectory:
            paths.setdefault(r.uav, []).append((r.x_m / km, r.y_m / km))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, (uav, pts) in enumerate(sorted(paths.items())):
        xs, ys = zip(*pts)
        c = colors[n % len(colors)]
        ax.plot(xs, ys, "-", color=c, lw=0.9, label=f"UAV{uav}")
        ax.plot(xs[0], ys[0], "o", color=c, ms=6)
    for tid, (x, y) in result.target_start.items():
        ax.plot(x / km, y / km, "^", mfc="none", mec="k", ms=8, ls="none")
        ex, ey = result.target_end[tid]
        tx, ty = zip(*result.target_paths.get(tid, [(x, y), (ex, ey)]))
        ax.plot([v / km for v in tx], [v / km for v in ty], ":", color="0.4", lw=0.8)
        ax.plot(ex / km, ey / km, "^", color="k", ms=7)
        ax.annotate(str(tid), (x / km, y / km), textcoords="offset points", xytext=(5, 5), fontsize=8)
    for tid, (x, y) in result.target_destroyed_at.items():
        ax.plot(x / km, y / km, "*", color="gold", mec="k", ms=16)
    s = result.summary
    ax.set_xlim(0, sc.area.width_m / km)
    ax.set_ylim(0, sc.area.height_m / km)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (km)")
    ax.set_ylabel("y north (km)")
    kind = f" SITL ({s['sitl']['airframe']}, {s.get('mode', '')})" if s.get("kind") == "sitl" else ""
    ax.set_title(
        f"{s['scenario']} / {s['planner']}{kind}, seed {s['seed']}, {s['steps']} steps: "
        f"{s['targets_destroyed']} destroyed, coverage {100 * s['coverage']:.1f}%",
        fontsize=10,
    )
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    symbols = [Line2D([], [], marker="o", color="0.3", ls="none", ms=6, label="UAV start"),
               Line2D([], [], marker="^", mfc="none", mec="k", ls="none", ms=8, label="target start"),
               Line2D([], [], marker="^", color="k", ls="none", ms=7, label="target end"),
               Line2D([], [], ls=":", color="0.4", lw=0.8, label="target track")]
    if result.target_destroyed_at:
        symbols.append(Line2D([], [], marker="*", color="gold", mec="k", ls="none", ms=12, label="destroyed"))
    if sc.threat:
        symbols.append(Patch(facecolor=(0.84, 0.15, 0.16, 0.18), edgecolor="tab:red", label="threat"))
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + symbols, loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
