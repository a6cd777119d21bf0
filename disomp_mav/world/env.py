"""One mission environment: the world's truth of a scenario stepped by its UAVs' decisions.

:class:`MissionEnv` is shaped like a PettingZoo ``ParallelEnv``: ``possible_agents`` (every UAV
of the scenario), ``agents`` (those flying now), ``reset(seed)`` giving each flying UAV's
:class:`~disomp_mav.planners.base.Observation`, and ``step(decisions)`` moving them (the
vehicle flies at most phi_max off its heading, whatever was asked), moving the targets,
resolving strikes at R_A, and giving ``(observations, rewards, terminations, truncations,
infos)``. An observation is what the UAV's own sensor shows; what it hears from the others is
the communication channel's to add (the kinematic simulator does, slot by slot). UAVs join and
are lost at the steps the scenario says. Deterministic for a seed: the targets' generator and
the start headings derive from it, as does the generator :attr:`comm_rng` hands the channel.

The kinematic simulator is this environment, the channel and the decision slots; the SITL
plan takes its start headings and its UAVs' spans from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import wrap_deg
from ..grid import Grid
from ..paper.attack import clamp_turn
from ..physical import uav_spans
from ..planners.observation import Decision, Observation, TargetSighting, ThreatSighting
from ..scenario import Scenario
from .metrics import StepRow, Track
from .truth import TargetTruth, sensed_threats

__all__ = ["MissionEnv", "grid_of", "initial_headings"]


def grid_of(sc: Scenario) -> Grid:
    return Grid(sc.area.nx, sc.area.ny, sc.area.cell_m)


def initial_headings(sc: Scenario, seed: int) -> dict[int, float]:
    """Each UAV's start heading: the scenario's, or drawn from the run's seed."""
    rng_init = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
    return {u.id: (u.heading_deg if u.heading_deg is not None else float(rng_init.uniform(-180, 180))) for u in sc.uav}


@dataclass
class _Uav:
    id: int
    x: float
    y: float
    heading: float
    destroyed_last: list[int] = field(default_factory=list)
    phase_steps: dict[str, int] = field(default_factory=dict)


class MissionEnv:
    """The mission of ``scenario`` over ``steps`` steps (default: the scenario's)."""

    def __init__(self, scenario: Scenario, steps: int | None = None):
        self.sc = scenario
        self.steps = scenario.steps if steps is None else steps
        self.possible_agents = sorted(u.id for u in scenario.uav)
        self.grid = grid_of(scenario)

    def spans(self) -> dict[int, tuple[int, int]]:
        """Each UAV's first and last step in this mission."""
        return uav_spans(self.sc, self.steps)

    @property
    def agents(self) -> list[int]:
        """The UAVs flying now, in id order."""
        return sorted(self._flying)

    # ------------------------------------------------------------------ the API

    def reset(self, seed: int) -> dict[int, Observation]:
        sc = self.sc
        self.seed = seed
        rng_targets, self.comm_rng, _ = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
        self.targets = TargetTruth(sc, rng_targets)
        self.start_headings = initial_headings(sc, seed)
        self._lost_at = {u.id: sc.lost_step(u.id) for u in sc.uav}
        self._flying: dict[int, _Uav] = {}     # in the order they joined
        self._finished: dict[int, _Uav] = {}
        self.step_k = 0
        self.rows: list[StepRow] = []
        self.events: list[dict] = []
        self.destroyed_at: dict[int, tuple[float, float]] = {}
        self.turns_clamped = 0
        self._detected: set[int] = set()
        t = self.targets
        self.target_start = {tid: (float(t.x[i]), float(t.y[i])) for i, tid in enumerate(t.ids)}
        self.target_paths = {tid: [self.target_start[tid]] for tid in t.ids}
        self._roster(0)
        return self._observe()

    def step(self, decisions: dict[int, Decision]):
        """Step ``step_k`` flown: every flying UAV's decision applied (in the order given),
        the targets moved, strikes resolved. ``infos[uav]`` holds its pose after the step,
        for every UAV that flew it (in the order they joined); ``rewards`` the value it
        destroyed; a lost UAV is terminated, and every UAV truncated after the last step."""
        m, k, t = self.sc.uav_model, self.step_k, self.targets
        missing = sorted(set(self._flying) - set(decisions))
        if missing:
            raise ValueError(f"step {k}: no decision for UAV {missing[0]}")
        for uid, dec in decisions.items():
            v = self._flying[uid]
            heading = clamp_turn(v.heading, dec.heading_deg, m.max_turn_deg)
            if abs(wrap_deg(heading - dec.heading_deg)) > 1e-6:
                self.turns_clamped += 1
            h = math.radians(heading)
            v.x, v.y, v.heading = v.x + m.step_m * math.cos(h), v.y + m.step_m * math.sin(h), heading
            v.phase_steps[dec.phase.value] = v.phase_steps.get(dec.phase.value, 0) + 1
        t.move()
        for i, tid in enumerate(t.ids):
            if t.alive[i]:
                self.target_paths[tid].append((float(t.x[i]), float(t.y[i])))
        rewards = {uid: 0.0 for uid in self._flying}
        for uid, dec in decisions.items():
            tid, v = dec.attack_target, self._flying[uid]
            if tid is not None and t.strike(tid, v.x, v.y, m.attack_radius_m):
                i = t.index(tid)
                self.destroyed_at[tid] = (float(t.x[i]), float(t.y[i]))
                v.destroyed_last.append(tid)
                rewards[uid] += float(t.value[i])
                self.events.append({"step": k + 1, "t_s": (k + 1) * m.step_s, "uav": uid, "target": tid, "kind": "destroyed"})
        infos = {}
        for uid, v in self._flying.items():
            self._row(k + 1, v)
            infos[uid] = {"x_m": v.x, "y_m": v.y, "heading_deg": v.heading}
        self.step_k = k + 1
        done = self.step_k >= self.steps
        before = set(self._flying)
        if not done:
            self._roster(self.step_k)
        terminations = {uid: uid not in self._flying for uid in before}
        truncations = {uid: done for uid in before}
        return (self._observe() if not done else {}), rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ what the run leaves

    def poses(self) -> dict[int, tuple[float, float]]:
        """Where each flying UAV is, in the order they joined."""
        return {uid: (v.x, v.y) for uid, v in self._flying.items()}

    @property
    def joined(self) -> list[int]:
        """The UAVs that joined at the current step, in the scenario's order."""
        return list(self._joined)

    def everyone(self) -> dict[int, _Uav]:
        return {**self._finished, **self._flying}

    def phase_steps(self) -> dict[int, dict[str, int]]:
        return {uid: v.phase_steps for uid, v in self.everyone().items()}

    def tracks(self) -> dict[int, Track]:
        return {uid: Track.of((r.t_s, r.x_m, r.y_m) for r in self.rows if r.uav == uid) for uid in self.everyone()}

    def target_end(self) -> dict[int, tuple[float, float]]:
        t = self.targets
        return {tid: (float(t.x[i]), float(t.y[i])) for i, tid in enumerate(t.ids)}

    # ------------------------------------------------------------------ inside

    def _row(self, k: int, v: _Uav) -> None:
        self.rows.append(StepRow(k, k * self.sc.uav_model.step_s, v.id, v.x, v.y, v.heading))

    def _roster(self, k: int) -> None:
        """The joins and losses of step ``k``, in the scenario's order."""
        self._joined = []
        for u in self.sc.uav:
            if u.join_step == k and u.id not in self._flying and u.id not in self._finished:
                self._flying[u.id] = v = _Uav(u.id, u.x_m, u.y_m, self.start_headings[u.id])
                self._joined.append(u.id)
                self._row(k, v)
            if self._lost_at[u.id] == k and u.id in self._flying:
                self._finished[u.id] = self._flying.pop(u.id)

    def _observe(self) -> dict[int, Observation]:
        """What each flying UAV's sensor shows at the start of the step (first sightings said
        as events, in id order); the messages it hears are not the environment's."""
        sc, k, t = self.sc, self.step_k, self.targets
        m = sc.uav_model
        out = {}
        for uid in sorted(self._flying):
            v = self._flying[uid]
            sights = tuple(
                TargetSighting(t.ids[i], float(t.x[i]), float(t.y[i]), float(t.heading[i]), float(t.speed[i]), float(t.value[i]))
                for i in t.seen_from(v.x, v.y, m.detect_radius_m))
            for s in sights:
                if s.id not in self._detected:
                    self._detected.add(s.id)
                    self.events.append({"step": k, "t_s": k * m.step_s, "uav": uid, "target": s.id, "kind": "detected"})
            threats = tuple(ThreatSighting(th.id, th.x_m, th.y_m, th.radius_m) for th in sensed_threats(sc, v.x, v.y))
            out[uid] = Observation(k, v.x, v.y, v.heading, sights, threats, (), tuple(v.destroyed_last))
            v.destroyed_last = []
        return out
