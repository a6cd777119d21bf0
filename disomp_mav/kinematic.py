"""The fast kinematic mission simulator.

One step: deliver the messages due, let every flying UAV's agent decide from its own
observation in its decision slot (id order), move the UAVs (the vehicle enforces the turn
limit) and the targets, resolve strikes at R_A, and send each UAV's messages through the
communication link. Ground truth (target motion, sensing, strikes) is
:mod:`disomp_mav.world.truth`, and the summary is :func:`disomp_mav.world.metrics.summarize`,
the same ones the SITL runs use. Deterministic for a seed: every random draw comes from
generators derived from it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .planners import Decision, Observation, TargetSighting, ThreatSighting
from .planners import make_agent
from .paper.attack import clamp_turn
from .paper.comm import CommChannel, StateReport, StepIntent
from .geometry import wrap_deg
from .grid import Grid
from .scenario import Scenario
from .world.metrics import StepRow, Track, summarize
from .world.truth import TargetTruth, sensed_threats

__all__ = ["RunResult", "simulate", "grid_of", "initial_headings"]


def grid_of(sc: Scenario) -> Grid:
    return Grid(sc.area.nx, sc.area.ny, sc.area.cell_m)


def initial_headings(sc: Scenario, seed: int) -> dict[int, float]:
    """Each UAV's start heading: the scenario's, or drawn from the run's seed."""
    rng_init = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
    return {u.id: (u.heading_deg if u.heading_deg is not None else float(rng_init.uniform(-180, 180))) for u in sc.uav}


@dataclass
class RunResult:
    """Everything a run produced: the summary and the data behind the plot."""

    scenario: Scenario
    summary: dict
    trajectory: list[StepRow]
    target_start: dict[int, tuple[float, float]]
    target_end: dict[int, tuple[float, float]]
    target_destroyed_at: dict[int, tuple[float, float]] = field(default_factory=dict)
    target_paths: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    tracks: dict | None = None  # uav -> metrics.Track of the flown path, when denser than the steps (SITL)
    step_s: float | None = None  # a step in simulated seconds (None: the scenario's, as the kinematic run flies it)


@dataclass
class _Uav:
    id: int
    x: float
    y: float
    heading: float
    agent: object
    rng: np.random.Generator
    destroyed_last: list[int] = field(default_factory=list)
    phase_steps: dict[str, int] = field(default_factory=dict)


def _comm_delay_steps(sc: Scenario) -> int:
    """Whole steps a message waits: ``delay_steps`` plus the steps ``latency_s`` spans."""
    return sc.comm.delay_steps + int(math.floor(sc.comm.latency_s / sc.uav_model.step_s + 1e-9))


def simulate(
    scenario: Scenario,
    planner: str = "disomp",
    steps: int | None = None,
    seed: int = 0,
    progress: bool = False,
) -> RunResult:
    """Run one mission and return its summary and trajectory."""
    wall0 = time.perf_counter()
    sc = scenario
    steps = sc.steps if steps is None else steps
    m = sc.uav_model
    grid = grid_of(sc)
    seq = np.random.SeedSequence(seed)
    rng_targets, rng_comm, _ = (np.random.default_rng(s) for s in seq.spawn(3))
    targets = TargetTruth(sc, rng_targets)
    channel = CommChannel(sc.comm, rng_comm, delay_steps=_comm_delay_steps(sc))
    init_heading = initial_headings(sc, seed)
    lost_at = {u.id: sc.lost_step(u.id) for u in sc.uav}

    flying: dict[int, _Uav] = {}
    finished: dict[int, _Uav] = {}
    rows: list[StepRow] = []
    events: list[dict] = []
    detected: set[int] = set()
    destroyed_at: dict[int, tuple[float, float]] = {}
    decision_ms: list[float] = []
    clamped = 0
    target_start = {tid: (float(targets.x[i]), float(targets.y[i])) for i, tid in enumerate(targets.ids)}
    target_paths = {tid: [target_start[tid]] for tid in targets.ids}

    def row(k: int, v: _Uav) -> None:
        rows.append(StepRow(k, k * m.step_s, v.id, v.x, v.y, v.heading))

    bar = None
    if progress:
        from .progress import Progress

        bar = Progress(steps, f"{sc.name}/{planner}", step_s=m.step_s)

    for k in range(steps):
        for u in sc.uav:
            if u.join_step == k and u.id not in flying and u.id not in finished:
                flying[u.id] = v = _Uav(u.id, u.x_m, u.y_m, init_heading[u.id], make_agent(planner, u.id, sc, grid),
                                        np.random.default_rng([seed, 7919, u.id]))
                row(k, v)
            if lost_at[u.id] == k and u.id in flying:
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
            seen_threats = tuple(ThreatSighting(t.id, t.x_m, t.y_m, t.radius_m) for t in sensed_threats(sc, v.x, v.y))
            obs = Observation(k, v.x, v.y, v.heading, sights, seen_threats, tuple(inbox.get(uid, ())), tuple(v.destroyed_last))
            v.destroyed_last = []
            t0 = time.perf_counter()
            decisions[uid] = dec = v.agent.decide(obs, v.rng)
            decision_ms.append((time.perf_counter() - t0) * 1000.0)
            intent = [StepIntent(uid, k, dec.x_m, dec.y_m, dec.heading_deg)]
            channel.send(k, uid, intent, {j: p for j, p in now.items() if j >= uid}, same_step=True)
            # UAVs that have decided hear it at their next decision (a step late, or later)
            earlier = {j: p for j, p in now.items() if j <= uid}
            if len(earlier) > 1:
                channel.send(k, uid, intent, earlier, same_step=channel.delay_steps > 0)

        # The vehicle flies at most phi_max off its heading, whatever the planner asked.
        for uid, dec in decisions.items():
            v = flying[uid]
            heading = clamp_turn(v.heading, dec.heading_deg, m.max_turn_deg)
            if abs(wrap_deg(heading - dec.heading_deg)) > 1e-6:
                clamped += 1
            h = math.radians(heading)
            v.x, v.y, v.heading = v.x + m.step_m * math.cos(h), v.y + m.step_m * math.sin(h), heading
            v.phase_steps[dec.phase.value] = v.phase_steps.get(dec.phase.value, 0) + 1

        targets.move()
        for i, tid in enumerate(targets.ids):
            if targets.alive[i]:
                target_paths[tid].append((float(targets.x[i]), float(targets.y[i])))
        for uid, dec in decisions.items():
            tid = dec.attack_target
            v = flying[uid]
            if tid is not None and targets.strike(tid, v.x, v.y, m.attack_radius_m):
                i = targets.index(tid)
                destroyed_at[tid] = (float(targets.x[i]), float(targets.y[i]))
                v.destroyed_last.append(tid)
                events.append({"step": k + 1, "t_s": (k + 1) * m.step_s, "uav": uid, "target": tid, "kind": "destroyed"})

        positions = {uid: (v.x, v.y) for uid, v in flying.items()}
        report = (k + 1) % sc.comm.interval_steps == 0
        for uid, v in flying.items():
            row(k + 1, v)
            msgs = list(decisions[uid].messages)
            if report:
                msgs.append(StateReport(uid, k + 1, v.x, v.y, v.heading))
            channel.send(k, uid, msgs, positions)
        if bar is not None:
            bar.update_to(k + 1)
    if bar is not None:
        bar.close()

    everyone = {**finished, **flying}
    tracks = {}
    for uid in everyone:
        tracks[uid] = Track.of((r.t_s, r.x_m, r.y_m) for r in rows if r.uav == uid)
    summary = summarize(
        sc, planner=planner, seed=seed, steps=steps, rows=rows, tracks=tracks, events=events, decision_ms=decision_ms,
        phase_steps={uid: v.phase_steps for uid, v in everyone.items()},
        comm={"sent": channel.sent, "delivered": channel.delivered, "lost": channel.lost, "out_of_range": channel.out_of_range},
        sim_time_s=steps * m.step_s, wall_s=time.perf_counter() - wall0,
        extra={"turns_clamped": clamped, "kind": "kinematic"},
    )
    target_end = {tid: (float(targets.x[i]), float(targets.y[i])) for i, tid in enumerate(targets.ids)}
    return RunResult(sc, summary, rows, target_start, target_end, destroyed_at, target_paths)
