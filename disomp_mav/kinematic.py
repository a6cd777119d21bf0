"""The fast kinematic mission simulator: ground truth, sensing, strikes, metrics.

One step: deliver the messages due, let every flying UAV's agent decide from its own
observation, move the UAVs (the vehicle enforces the turn limit) and the targets,
resolve strikes at R_A, and send each UAV's messages through the communication link.
Deterministic for a seed: every random draw comes from generators derived from it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .agent import Decision, Observation, TargetSighting, ThreatSighting, make_agent
from .attack import clamp_turn
from .comm import CommChannel, StateReport, StepIntent
from .geometry import segment_point_distance, segments_distance_min, wrap_deg
from .grid import CoverageMap, Grid
from .scenario import Scenario

__all__ = ["RunResult", "TargetTruth", "simulate", "grid_of"]


def grid_of(sc: Scenario) -> Grid:
    return Grid(sc.area.nx, sc.area.ny, sc.area.cell_m)


@dataclass
class RunResult:
    """Everything a run produced: the summary and the data behind the plot."""

    scenario: Scenario
    summary: dict
    trajectory: list[tuple[int, int, float, float, float]]  # step, uav, x_m, y_m, heading_deg
    target_start: dict[int, tuple[float, float]]
    target_end: dict[int, tuple[float, float]]
    target_destroyed_at: dict[int, tuple[float, float]] = field(default_factory=dict)
    target_paths: dict[int, list[tuple[float, float]]] = field(default_factory=dict)


class TargetTruth:
    """Ground truth of the targets."""

    def __init__(self, sc: Scenario, rng: np.random.Generator):
        t = sc.target
        self.ids = [x.id for x in t]
        self.x = np.array([x.x_m for x in t], dtype=float)
        self.y = np.array([x.y_m for x in t], dtype=float)
        self.heading = np.array([x.heading_deg for x in t], dtype=float)
        self.value = np.array([x.value for x in t], dtype=float)
        self.random = np.array([x.motion == "random" for x in t], dtype=bool)
        self.speed = np.full(len(t), sc.target_model.speed_mps)
        self.alive = np.ones(len(t), dtype=bool)
        self._sc, self._rng = sc, rng

    def move(self) -> None:
        sc = self._sc
        turn = sc.target_model.random_turn_deg
        draws = self._rng.uniform(-turn, turn, len(self.ids))  # drawn every step, used where random
        self.heading = np.where(self.random, self.heading + draws, self.heading)
        h = np.radians(self.heading)
        step = self.speed * sc.uav_model.step_s * self.alive
        x, y = self.x + step * np.cos(h), self.y + step * np.sin(h)
        w, hgt = sc.area.width_m, sc.area.height_m
        if sc.target_model.border == "reflect":
            hx = (x < 0) | (x > w)
            x = np.where(x < 0, -x, np.where(x > w, 2 * w - x, x))
            self.heading = np.where(hx, 180.0 - self.heading, self.heading)
            hy = (y < 0) | (y > hgt)
            y = np.where(y < 0, -y, np.where(y > hgt, 2 * hgt - y, y))
            self.heading = np.where(hy, -self.heading, self.heading)
        else:  # stop at the edge
            out = (x < 0) | (x > w) | (y < 0) | (y > hgt)
            self.speed = np.where(out, 0.0, self.speed)
            x, y = np.clip(x, 0, w), np.clip(y, 0, hgt)
        self.x, self.y = x, y
        self.heading = (self.heading + 180.0) % 360.0 - 180.0

    def seen_from(self, x_m: float, y_m: float, radius_m: float) -> list[int]:
        """Indices of live targets within ``radius_m`` of the point."""
        d2 = (self.x - x_m) ** 2 + (self.y - y_m) ** 2
        return list(np.flatnonzero(self.alive & (d2 <= radius_m * radius_m)))


@dataclass
class _Uav:
    id: int
    x: float
    y: float
    heading: float
    agent: object
    rng: np.random.Generator
    destroyed_last: list[int] = field(default_factory=list)
    destroyed: int = 0
    distance_m: float = 0.0
    phase_steps: dict[str, int] = field(default_factory=dict)


def simulate(
    scenario: Scenario,
    planner: str = "disomp",
    steps: int | None = None,
    seed: int = 0,
    progress: bool = False,
) -> RunResult:
    """Run one mission and return its summary and trajectory."""
    sc = scenario
    steps = sc.steps if steps is None else steps
    m = sc.uav_model
    grid = grid_of(sc)
    seq = np.random.SeedSequence(seed)
    rng_targets, rng_comm, rng_init = (np.random.default_rng(s) for s in seq.spawn(3))
    targets = TargetTruth(sc, rng_targets)
    channel = CommChannel(sc.comm, rng_comm)
    truth_cov = CoverageMap(grid, m.detect_radius_m)
    init_heading = {u.id: (u.heading_deg if u.heading_deg is not None else float(rng_init.uniform(-180, 180))) for u in sc.uav}
    threats = [(t, t.radius_m * m.threat_margin_ratio + m.threat_sense_m) for t in sc.threat]

    flying: dict[int, _Uav] = {}
    finished: dict[int, _Uav] = {}
    trajectory: list[tuple[int, int, float, float, float]] = []
    events: list[dict] = []
    detected: set[int] = set()
    destroyed_at: dict[int, tuple[float, float]] = {}
    decision_s: list[float] = []
    min_sep = math.inf
    min_clear = math.inf
    min_border = math.inf
    max_turn = 0.0
    clamped = 0
    coverage_curve: list[tuple[int, float]] = []
    target_start = {tid: (float(targets.x[i]), float(targets.y[i])) for i, tid in enumerate(targets.ids)}
    target_paths = {tid: [target_start[tid]] for tid in targets.ids}

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, unit="step", desc=f"{sc.name}/{planner}", leave=False)

    for k in range(steps):
        for u in sc.uav:
            if u.join_step == k and u.id not in flying and u.id not in finished:
                flying[u.id] = _Uav(u.id, u.x_m, u.y_m, init_heading[u.id], make_agent(planner, u.id, sc, grid),
                                    np.random.default_rng([seed, 7919, u.id]))
                truth_cov.mark(u.x_m, u.y_m)
                trajectory.append((k, u.id, u.x_m, u.y_m, init_heading[u.id]))
            if u.lost_step == k and u.id in flying:
                finished[u.id] = flying.pop(u.id)
        inbox = channel.deliver(k)
        now = {uid: (v.x, v.y) for uid, v in flying.items()}
        decisions: dict[int, Decision] = {}
        # Decision slots in id order: each UAV's committed next step goes out at once and
        # reaches the UAVs whose slot is later in this step, if the link has no delay.
        for uid in sorted(flying):
            v = flying[uid]
            for rcv, msgs in channel.deliver(k).items():
                inbox.setdefault(rcv, []).extend(msgs)
            sights = tuple(
                TargetSighting(targets.ids[i], float(targets.x[i]), float(targets.y[i]), float(targets.heading[i]),
                               float(targets.speed[i]), float(targets.value[i]))
                for i in targets.seen_from(v.x, v.y, m.detect_radius_m)
            )
            for s in sights:
                if s.id not in detected:
                    detected.add(s.id)
                    events.append({"step": k, "t_s": k * m.step_s, "uav": uid, "target": s.id, "kind": "detected"})
            seen_threats = tuple(
                ThreatSighting(t.id, t.x_m, t.y_m, t.radius_m)
                for t, rng_m in threats
                if math.hypot(v.x - t.x_m, v.y - t.y_m) <= rng_m
            )
            obs = Observation(k, v.x, v.y, v.heading, sights, seen_threats, tuple(inbox.get(uid, ())), tuple(v.destroyed_last))
            v.destroyed_last = []
            t0 = time.perf_counter()
            decisions[uid] = dec = v.agent.decide(obs, v.rng)
            decision_s.append(time.perf_counter() - t0)
            later = {j: p for j, p in now.items() if j > uid or j == uid}
            channel.send(k, uid, [StepIntent(uid, k, dec.x_m, dec.y_m, dec.heading_deg)], later, same_step=True)

        # The vehicle flies at most phi_max off its heading, whatever the planner asked.
        old = {uid: (v.x, v.y) for uid, v in flying.items()}
        for uid, dec in decisions.items():
            v = flying[uid]
            heading = clamp_turn(v.heading, dec.heading_deg, m.max_turn_deg)
            if abs(wrap_deg(heading - dec.heading_deg)) > 1e-6:
                clamped += 1
            max_turn = max(max_turn, abs(wrap_deg(heading - v.heading)))
            h = math.radians(heading)
            v.x, v.y, v.heading = v.x + m.step_m * math.cos(h), v.y + m.step_m * math.sin(h), heading
            v.distance_m += m.step_m
            v.phase_steps[dec.phase.value] = v.phase_steps.get(dec.phase.value, 0) + 1
            min_border = min(min_border, v.x, v.y, sc.area.width_m - v.x, sc.area.height_m - v.y)
            for t in sc.threat:
                ox, oy = old[uid]
                min_clear = min(min_clear, segment_point_distance(ox, oy, v.x, v.y, t.x_m, t.y_m) - t.radius_m)
        ids = sorted(flying)
        if len(ids) > 1:
            p0 = np.array([old[i] for i in ids])
            p1 = np.array([(flying[i].x, flying[i].y) for i in ids])
            a, b = np.triu_indices(len(ids), 1)
            min_sep = min(min_sep, float(segments_distance_min(p0[a], p1[a], p0[b], p1[b]).min()))

        targets.move()
        for i, tid in enumerate(targets.ids):
            if targets.alive[i]:
                target_paths[tid].append((float(targets.x[i]), float(targets.y[i])))
        for uid, dec in decisions.items():
            tid = dec.attack_target
            if tid is None:
                continue
            i = targets.ids.index(tid)
            v = flying[uid]
            if targets.alive[i] and math.hypot(targets.x[i] - v.x, targets.y[i] - v.y) <= m.attack_radius_m:
                targets.alive[i] = False
                destroyed_at[tid] = (float(targets.x[i]), float(targets.y[i]))
                v.destroyed_last.append(tid)
                v.destroyed += 1
                events.append({"step": k + 1, "t_s": (k + 1) * m.step_s, "uav": uid, "target": tid, "kind": "destroyed"})

        positions = {uid: (v.x, v.y) for uid, v in flying.items()}
        report = (k + 1) % sc.comm.interval_steps == 0
        for uid, v in flying.items():
            truth_cov.mark(v.x, v.y)
            trajectory.append((k + 1, uid, v.x, v.y, v.heading))
            msgs = list(decisions[uid].messages)
            if report:
                msgs.append(StateReport(uid, k + 1, v.x, v.y, v.heading))
            channel.send(k, uid, msgs, positions)
        if (k + 1) % 10 == 0 or k + 1 == steps:
            coverage_curve.append((k + 1, round(truth_cov.fraction, 6)))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()

    everyone = {**finished, **flying}
    dec_ms = np.array(decision_s) * 1000.0
    destroyed_ids = [e["target"] for e in events if e["kind"] == "destroyed"]
    summary = {
        "scenario": sc.name,
        "planner": planner,
        "seed": seed,
        "steps": steps,
        "targets_destroyed": len(destroyed_ids),
        "attack_value": float(sum(targets.value[targets.ids.index(t)] for t in destroyed_ids)),
        "coverage": round(truth_cov.fraction, 6),
        "events": events,
        "min_separation_m": None if math.isinf(min_sep) else round(min_sep, 3),
        "min_threat_clearance_m": None if math.isinf(min_clear) else round(min_clear, 3),
        "min_border_clearance_m": None if math.isinf(min_border) else round(min_border, 3),
        "max_turn_deg": round(max_turn, 6),
        "turns_clamped": clamped,
        "decision_ms": {
            "median": round(float(np.median(dec_ms)), 4) if len(dec_ms) else None,
            "p99": round(float(np.percentile(dec_ms, 99)), 4) if len(dec_ms) else None,
        },
        "targets_detected": len(detected),
        "coverage_curve": coverage_curve,
        "comm": {"sent": channel.sent, "delivered": channel.delivered, "lost": channel.lost, "out_of_range": channel.out_of_range},
        "uavs": [
            {"uav": v.id, "targets_destroyed": v.destroyed, "distance_m": v.distance_m, "phase_steps": dict(sorted(v.phase_steps.items()))}
            for v in sorted(everyone.values(), key=lambda v: v.id)
        ],
    }
    target_end = {tid: (float(targets.x[i]), float(targets.y[i])) for i, tid in enumerate(targets.ids)}
    return RunResult(sc, summary, trajectory, target_start, target_end, destroyed_at, target_paths)
