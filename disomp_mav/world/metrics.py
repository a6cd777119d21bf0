"""summary.json from what the UAVs flew: one function for kinematic and SITL runs.

Inputs are the run's trajectory at each step (``StepRow``: where each flying UAV was at the
start of each step, and at the end of the last) and, per UAV, a denser track (``Track``: time
samples of the flown path; in the kinematic simulator the same step positions, in SITL the
vehicles' telemetry). From them:

- coverage: the share of cells within R_S of a step position (the kinematic definition, so
  both kinds of run are measured alike), and its curve every 10 steps;
- min_separation_m: the closest approach of two UAVs, time-aligned on a common grid and
  taken over each interval as two points moving linearly;
- min_threat_clearance_m: the closest any track segment comes to a threat circle (R_T, not
  the margin); min_border_clearance_m: the closest any sample comes to the area's edge;
- max_turn_deg: the largest change of direction between two consecutive step chords (the
  first chord against the heading at the first row);
- distance_m per UAV: the length of its track.

:func:`probe_detection` is not part of the summary: a search measure that the benchmark
reports beside the targets destroyed, with :func:`swept_area_bound`, the most any search
can expect of it (see their docstrings).

Frames: local metres (x east, y north); headings in degrees counter-clockwise from east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..geometry import segments_distance_min, wrap_deg
from ..grid import CoverageMap, Grid
from ..scenario import Scenario, Target
from .truth import TargetTruth

__all__ = ["StepRow", "Track", "summarize", "mission_metrics", "coverage_of", "probe_detection", "swept_area_bound",
           "broken_invariants", "min_separation", "threat_clearances"]


@dataclass(frozen=True)
class StepRow:
    """Where one UAV was at the start of ``step`` (``t_s`` simulated seconds from step 0)."""

    step: int
    t_s: float
    uav: int
    x_m: float
    y_m: float
    heading_deg: float


@dataclass(frozen=True)
class Track:
    """Samples of one UAV's flown path: times (s) and positions (m), in time order."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray

    @classmethod
    def of(cls, rows) -> "Track":
        """From (t_s, x_m, y_m) tuples."""
        a = np.asarray(list(rows), dtype=float).reshape(-1, 3)
        return cls(a[:, 0], a[:, 1], a[:, 2])


def _grid(sc: Scenario) -> Grid:
    return Grid(sc.area.nx, sc.area.ny, sc.area.cell_m)


def coverage_of(sc: Scenario, rows: list[StepRow], steps: int) -> tuple[float, list[tuple[int, float]]]:
    """Final coverage and the curve (step, fraction) every 10 steps and at the last."""
    cov = CoverageMap(_grid(sc), sc.uav_model.detect_radius_m)
    by_step: dict[int, list[StepRow]] = {}
    for r in rows:
        by_step.setdefault(r.step, []).append(r)
    curve = []
    for r in by_step.get(0, []):
        cov.mark(r.x_m, r.y_m)
    for s in range(1, steps + 1):
        for r in by_step.get(s, []):
            cov.mark(r.x_m, r.y_m)
        if s % 10 == 0 or s == steps:
            curve.append((s, round(cov.fraction, 6)))
    return round(cov.fraction, 6), curve


PROBES = 2000
PROBE_SEED = 0x5EA5C4


def probe_detection(sc: Scenario, rows: list[StepRow], steps: int, probes: int = PROBES, seed: int = PROBE_SEED) -> float:
    """The share of probe targets that came within R_S of a UAV's step position.

    Probes are targets drawn like a generated scenario's: uniform start over the area and
    uniform heading, moving as the scenario's targets do (the world's own motion: speed,
    border, and each probe taking the motion kind, straight or random, of the scenario's
    targets in turn), and never destroyed. A probe counts once it is within R_S of a UAV at
    the start of a step, as a target is sighted. The draw depends on ``seed`` alone, so
    every planner meets the same probes.

    It is the chance that one more target of the scenario's kind, placed at random, would
    have been found: a measure of the search that does not hang on where the scenario's
    own few targets happen to be.
    """
    rng = np.random.default_rng(seed)
    w, h = sc.area.width_m, sc.area.height_m
    kinds = [t.motion for t in sc.target] or ["straight"]
    x, y = rng.uniform(0.0, w, probes), rng.uniform(0.0, h, probes)
    head = rng.uniform(-180.0, 180.0, probes)
    cast = tuple(Target(id=i, x_m=float(x[i]), y_m=float(y[i]), heading_deg=float(head[i]), motion=kinds[i % len(kinds)])
                 for i in range(probes))
    truth = TargetTruth(replace(sc, target=cast), np.random.default_rng([seed, 1]))
    by_step: dict[int, list[tuple[float, float]]] = {}
    for r in rows:
        by_step.setdefault(r.step, []).append((r.x_m, r.y_m))
    r2 = sc.uav_model.detect_radius_m ** 2
    seen = np.zeros(probes, dtype=bool)
    for k in range(steps):
        for ux, uy in by_step.get(k, ()):
            seen |= (truth.x - ux) ** 2 + (truth.y - uy) ** 2 <= r2
        truth.move()
    return float(seen.mean()) if probes else math.nan


def swept_area_bound(sc: Scenario, steps: int) -> float:
    """The most of :func:`probe_detection` that any planner can expect over ``steps``: the
    area the UAVs' footprints can sweep, as a share of the whole.

    Targets not yet found are nowhere denser than at the start (uniform), so a UAV finds
    them at most as fast as its footprint (2 R_S wide, plus the disk it starts with) sweeps
    new ground relative to them: at the mean of |V_u - V_T| over the targets' headings,
    which for targets at a tenth of the UAV's speed is a quarter of a percent above V_u.
    Each UAV counts from its join step to the step it is lost.
    """
    m = sc.uav_model
    ratio = sc.target_model.speed_mps / m.speed_mps if m.speed_mps > 0 else 0.0
    theta = np.linspace(0.0, 2.0 * math.pi, 3600, endpoint=False)
    relative = float(np.mean(np.sqrt(1.0 + ratio * ratio - 2.0 * ratio * np.cos(theta))))
    area = 0.0
    for u in sc.uav:
        end = sc.lost_step(u.id)
        flown = max(0, min(steps, steps if end is None else end) - u.join_step)
        if u.join_step < steps:
            area += math.pi * m.detect_radius_m ** 2 + 2.0 * m.detect_radius_m * m.step_m * flown * relative
    return min(1.0, area / (sc.area.width_m * sc.area.height_m))


def broken_invariants(sc: Scenario, summary: dict) -> list[str]:
    """What a run's summary says it broke, one phrase each: two UAVs closer than d_min, a
    UAV inside a threat or outside the area, a turn above phi_max (flown, or asked for and
    clamped). Empty when it broke none."""
    bad = []
    sep, threat, border = summary["min_separation_m"], summary["min_threat_clearance_m"], summary["min_border_clearance_m"]
    if sep is not None and sep < sc.uav_model.min_separation_m:
        bad.append(f"separation {sep:.1f} m")
    if threat is not None and threat < 0:
        bad.append(f"inside a threat by {-threat:.1f} m")
    if border is not None and border < 0:
        bad.append("outside the area")
    if summary["max_turn_deg"] > sc.uav_model.max_turn_deg + 1e-9 or summary.get("turns_clamped"):
        bad.append(f"turn {summary['max_turn_deg']:.2f} deg")
    return bad


def _max_turn(rows: list[StepRow]) -> float:
    by_uav: dict[int, list[StepRow]] = {}
    for r in sorted(rows, key=lambda r: (r.uav, r.step)):
        by_uav.setdefault(r.uav, []).append(r)
    worst = 0.0
    for pts in by_uav.values():
        prev = pts[0].heading_deg
        for a, b in zip(pts, pts[1:]):
            if math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) < 1e-9:
                continue
            chord = math.degrees(math.atan2(b.y_m - a.y_m, b.x_m - a.x_m))
            worst = max(worst, abs(wrap_deg(chord - prev)))
            prev = chord
    return worst


def min_separation(tracks: dict[int, Track], grid_dt_s: float) -> float:
    """The closest horizontal approach of any two tracks: positions interpolated on a common
    time grid of ``grid_dt_s``, and the distance between the segments of consecutive samples."""
    ids = sorted(tracks)
    if len(ids) < 2:
        return math.inf
    t0 = min(float(tracks[i].t_s[0]) for i in ids)
    t1 = max(float(tracks[i].t_s[-1]) for i in ids)
    n = int(math.floor((t1 - t0) / grid_dt_s + 1e-9)) + 1
    grid = t0 + grid_dt_s * np.arange(n)
    xs, ys = [], []
    for i in ids:
        tr = tracks[i]
        inside = (grid >= tr.t_s[0] - 1e-9) & (grid <= tr.t_s[-1] + 1e-9)
        xs.append(np.where(inside, np.interp(grid, tr.t_s, tr.x_m), np.nan))
        ys.append(np.where(inside, np.interp(grid, tr.t_s, tr.y_m), np.nan))
    best = math.inf
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            p = np.stack([xs[a], ys[a]], axis=-1)
            q = np.stack([xs[b], ys[b]], axis=-1)
            ok = ~(np.isnan(p[:-1, 0]) | np.isnan(p[1:, 0]) | np.isnan(q[:-1, 0]) | np.isnan(q[1:, 0]))
            if ok.any():
                d = segments_distance_min(p[:-1][ok], p[1:][ok], q[:-1][ok], q[1:][ok])
                best = min(best, float(d.min()))
    return best


def threat_clearances(sc: Scenario, tracks: dict[int, Track]) -> dict[int, float]:
    """Per threat (by id), the closest any track segment comes to its circle (R_T; negative
    inside), or inf when there is no track."""
    out = {}
    for t in sc.threat:
        best = math.inf
        for tr in tracks.values():
            if len(tr.t_s) == 1:
                best = min(best, math.hypot(tr.x_m[0] - t.x_m, tr.y_m[0] - t.y_m) - t.radius_m)
            ax, ay, bx, by = tr.x_m[:-1], tr.y_m[:-1], tr.x_m[1:], tr.y_m[1:]
            dx, dy = bx - ax, by - ay
            den = dx * dx + dy * dy
            with np.errstate(invalid="ignore", divide="ignore"):
                u = np.where(den > 0, np.clip(((t.x_m - ax) * dx + (t.y_m - ay) * dy) / np.where(den > 0, den, 1.0), 0.0, 1.0), 0.0)
            if len(u):
                d = np.hypot(ax + u * dx - t.x_m, ay + u * dy - t.y_m) - t.radius_m
                best = min(best, float(d.min()))
        out[t.id] = best
    return out


def _min_threat_clearance(sc: Scenario, tracks: dict[int, Track]) -> float:
    return min(threat_clearances(sc, tracks).values(), default=math.inf)


def _min_border(sc: Scenario, tracks: dict[int, Track]) -> float:
    w, h = sc.area.width_m, sc.area.height_m
    best = math.inf
    for tr in tracks.values():
        best = min(best, float(np.min(np.minimum(np.minimum(tr.x_m, tr.y_m), np.minimum(w - tr.x_m, h - tr.y_m)))))
    return best


def _length(tr: Track) -> float:
    return float(np.sum(np.hypot(np.diff(tr.x_m), np.diff(tr.y_m))))


def _round(v: float, nd: int = 3):
    return None if math.isinf(v) else round(v, nd)


def mission_metrics(sc: Scenario, *, steps: int, rows: list[StepRow], tracks: dict[int, Track], events: list[dict],
                    grid_dt_s: float) -> dict:
    """What the UAVs did to the mission, from where they flew: the summary's mission measures
    (coverage and its curve, targets detected and destroyed, attack value, separation, threat
    and border clearance, the largest turn). :func:`summarize` and ``disomp analyze`` both
    take them from here."""
    coverage, curve = coverage_of(sc, rows, steps)
    destroyed = [e for e in events if e["kind"] == "destroyed"]
    values = {t.id: t.value for t in sc.target}
    return {
        "targets_destroyed": len(destroyed),
        "attack_value": float(sum(values.get(e["target"], 0.0) for e in destroyed)),
        "coverage": coverage,
        "min_separation_m": _round(min_separation(tracks, grid_dt_s)),
        "min_threat_clearance_m": _round(_min_threat_clearance(sc, tracks)),
        "min_border_clearance_m": _round(_min_border(sc, tracks)) if tracks else None,
        "max_turn_deg": round(_max_turn(rows), 6),
        "targets_detected": len({e["target"] for e in events if e["kind"] == "detected"}),
        "coverage_curve": curve,
    }


def summarize(sc: Scenario, *, planner: str, seed: int, steps: int, rows: list[StepRow], tracks: dict[int, Track],
              events: list[dict], decision_ms: list[float], phase_steps: dict[int, dict[str, int]],
              comm: dict, sim_time_s: float, wall_s: float, grid_dt_s: float | None = None, extra: dict | None = None) -> dict:
    """The run's summary (DESIGN.md section 7). ``events`` are dicts with step, t_s, uav,
    target and kind ("detected" or "destroyed"), in the order they happened; ``grid_dt_s``
    is the time grid of the separation measure (default: one step)."""
    grid_dt_s = grid_dt_s or sc.uav_model.step_s
    m = mission_metrics(sc, steps=steps, rows=rows, tracks=tracks, events=events, grid_dt_s=grid_dt_s)
    destroyed = [e for e in events if e["kind"] == "destroyed"]
    dec = np.asarray(decision_ms, dtype=float)
    uav_ids = sorted({r.uav for r in rows} | set(tracks))
    summary = {
        "scenario": sc.name,
        "planner": planner,
        "seed": seed,
        "steps": steps,
        "time": {"t_s": "simulated seconds from the start of step 0, in every output of the run; step k starts at "
                        "k * step_s", "step_s": round(sim_time_s / steps, 6) if steps else None},
        "targets_destroyed": m["targets_destroyed"],
        "attack_value": m["attack_value"],
        "coverage": m["coverage"],
        "events": events,
        "min_separation_m": m["min_separation_m"],
        "min_threat_clearance_m": m["min_threat_clearance_m"],
        "min_border_clearance_m": m["min_border_clearance_m"],
        "max_turn_deg": m["max_turn_deg"],
        "decision_ms": {
            "median": round(float(np.median(dec)), 4) if len(dec) else None,
            "p99": round(float(np.percentile(dec, 99)), 4) if len(dec) else None,
        },
        "targets_detected": m["targets_detected"],
        "coverage_curve": m["coverage_curve"],
        "comm": comm,
        "uavs": [
            {"uav": u, "targets_destroyed": sum(e["uav"] == u for e in destroyed),
             "distance_m": round(_length(tracks[u]), 3) if u in tracks else 0.0,
             "phase_steps": dict(sorted(phase_steps.get(u, {}).items()))}
            for u in uav_ids
        ],
        "sim_time_s": round(sim_time_s, 3),
        "wall_s": round(wall_s, 3),
    }
    if extra:
        summary.update(extra)
    return summary
