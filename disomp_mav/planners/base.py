"""The base of every planner: one Agent per UAV, deciding its next step from what it observes.

An agent knows only what its own sensor shows it (:class:`Observation`) and what arrives
from other UAVs as messages (:mod:`disomp_mav.paper.comm`). Each step it returns a
:class:`Decision`: the heading for the next step of length d, at most phi_max from the
current heading, the target it attacks, and the messages it sends.

All agents share the attack module, the threat avoidance, target claims and the safety
filter, which keeps every step inside the area, out of every known keep-out, at least
d_min from where neighbours can be, and *viable*: from the new pose one of the two
max-turn circles is clear, so a safe next step always exists (``safety``); targets are
tracked, chosen and intercepted as ``targets`` says. Planners differ in how they search
(:meth:`Agent.search`): the built-in ones are the other modules of this package.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from ..geometry import heading_to, wrap_deg
from ..grid import Grid
from ..paper.avoid import KeepOut, avoidance_path, first_blocking, must_avoid
from ..paper.comm import Message, NeighbourTable, StateReport, StepIntent, TargetClaim, TargetDestroyed
from ..scenario import Scenario
from .observation import Decision, Observation, TargetSighting, ThreatSighting
from .phases import Event, Phase, next_phase
from .safety import Limits, Safety, evaluate, pick, toward
from .targets import TargetChoice, _Track

__all__ = [
    "TargetSighting",
    "ThreatSighting",
    "Observation",
    "Decision",
    "Agent",
]


@dataclass
class _Knowledge:
    tracks: dict[int, _Track] = field(default_factory=dict)
    destroyed: set[int] = field(default_factory=set)
    claims: dict[int, TargetClaim] = field(default_factory=dict)
    keepouts: dict[int, KeepOut] = field(default_factory=dict)


class Agent(TargetChoice, ABC):
    """The parts every planner shares; a planner subclasses it and provides :meth:`search`
    (the heading its search wants). Ingest, target choice, the attack, avoidance, claims and
    the safety filter (:mod:`.safety`, under this UAV's :attr:`limits`) are this class's: a
    planner of its own (docs/planners.md) gets them all."""

    planner = "base"

    def __init__(self, uav_id: int, scenario: Scenario, grid: Grid):
        self.id = uav_id
        self.sc = scenario
        self.grid = grid
        m = scenario.uav_model
        self._d = m.step_m
        self._phi = m.max_turn_deg
        self._rho = m.turn_radius_m
        self._judgment_reach_m = self._d + 2.0 * self._rho  # a step and a turning diameter
        self._track_timeout = max(3, math.ceil(2.0 * m.detect_radius_m / self._d))
        self.neighbours = NeighbourTable(self._d, scenario.comm.neighbour_timeout_steps)
        self.know = _Knowledge()
        self.phase = Phase.SEARCH
        self._resume = Phase.SEARCH
        self._target: int | None = None
        self._avoid_path: np.ndarray | None = None
        self._avoid_goal: tuple[float, float] | None = None
        self.limits = Limits.of(scenario)
        self._offsets = self.limits.offsets_deg

    # ------------------------------------------------------------------ ingest

    def _ingest(self, obs: Observation) -> list[Message]:
        out: list[Message] = []
        k = self.know
        for msg in obs.messages:
            if isinstance(msg, StateReport):
                if self.neighbours.update(msg):
                    self._heard(msg)
            elif isinstance(msg, StepIntent):
                self.neighbours.intend(msg)
            elif isinstance(msg, TargetClaim):
                old = k.claims.get(msg.target)
                if old is None or msg.step >= old.step or old.uav == msg.uav:
                    k.claims[msg.target] = msg
            elif isinstance(msg, TargetDestroyed):
                k.destroyed.add(msg.target)
        for tid in obs.destroyed:
            if tid not in k.destroyed:
                k.destroyed.add(tid)
                out.append(TargetDestroyed(self.id, obs.step, tid))
        for s in obs.targets:
            if s.id not in k.destroyed:
                k.tracks[s.id] = _Track(s, obs.step)
        lam = self.sc.uav_model.threat_margin_ratio
        for t in obs.threats:
            if t.id not in k.keepouts:
                k.keepouts[t.id] = KeepOut(t.id, t.x_m, t.y_m, lam * t.radius_m)
                self._threat_found(k.keepouts[t.id])
        return out

    def _heard(self, report: StateReport) -> None:
        """A new state report of a neighbour arrived (hook)."""

    def _threat_found(self, keepout: KeepOut) -> None:
        """A threat was sensed for the first time (hook)."""

    # ------------------------------------------------------------------ avoidance

    def _try_avoid(self, obs: Observation, goal: tuple[float, float]) -> bool:
        """Threat judgment on the way to ``goal``; on a block, plan a Dubins path around it."""
        threats = list(self.know.keepouts.values())
        if not threats:
            return False
        blocker = first_blocking(obs.x_m, obs.y_m, goal[0], goal[1], threats)
        if blocker is None or not must_avoid(obs.x_m, obs.y_m, self._judgment_reach_m, blocker):
            return False
        path = avoidance_path(
            obs.x_m, obs.y_m, obs.heading_deg, goal[0], goal[1], blocker, threats,
            self._rho * 1.05, self._d, self.sc.area.width_m, self.sc.area.height_m,
        )
        if path is None:
            return False
        self._avoid_path, self._avoid_goal = path, goal
        return True

    def _follow(self, obs: Observation) -> float:
        """Heading to the first point of the avoidance path one step ahead or more."""
        path = self._avoid_path
        d2 = (path[:, 0] - obs.x_m) ** 2 + (path[:, 1] - obs.y_m) ** 2
        near = int(np.argmin(d2))
        ahead = np.flatnonzero(d2[near:] >= self._d * self._d)
        j = near + int(ahead[0]) if len(ahead) else len(path) - 1
        self._avoid_path = path[near:]
        return heading_to(obs.x_m, obs.y_m, path[j, 0], path[j, 1])

    def _way_clear(self, obs: Observation, goal: tuple[float, float]) -> bool:
        return first_blocking(obs.x_m, obs.y_m, goal[0], goal[1], list(self.know.keepouts.values())) is None

    # ------------------------------------------------------------------ decision

    def _event(self, event: Event) -> None:
        new = next_phase(self.phase, event, self._resume)
        if new is Phase.AVOID and self.phase is not Phase.AVOID:
            self._resume = self.phase
        if new is not Phase.AVOID:
            self._avoid_path = None
        self.phase = new

    @property
    def _attacking(self) -> bool:
        return self.phase is Phase.ATTACK or (self.phase is Phase.AVOID and self._resume is Phase.ATTACK)

    def _goal(self, obs: Observation) -> tuple[float, tuple[float, float]]:
        """In ATTACK or ESCAPE: the heading wanted and the point it leads to."""
        if self._attacking:
            return self._attack_heading(obs, self._target)
        return heading_to(obs.x_m, obs.y_m, *self._escape_goal), self._escape_goal

    def decide(self, obs: Observation, rng: np.random.Generator) -> Decision:
        """The next step; updates this agent's own memory (maps, tracks, phase)."""
        out = self._ingest(obs)
        neighbours = self.neighbours.predicted(obs.step)
        self._update_maps(obs, neighbours)

        target = self._choose_target(obs)
        if target is not None and (not self._attacking or target != self._target):
            self._target = target
            if self.phase is not Phase.ATTACK:
                self._event(Event.TARGET)
        elif target is None and self._attacking:
            self._target = None
            self._event(Event.DONE)
        self._phase_events(obs)

        if self.phase in (Phase.ATTACK, Phase.ESCAPE):
            want, goal = self._goal(obs)
            if not self._try_avoid(obs, goal):
                return self._decision(obs, self._toward(obs, want, neighbours), out)
            self._event(Event.BLOCKED)
        if self.phase is Phase.AVOID:
            goal = self._goal(obs)[1] if self._resume is not Phase.SEARCH else self._avoid_goal
            if not (self._way_clear(obs, goal) or self._avoid_path is None or len(self._avoid_path) < 2):
                return self._decision(obs, self._toward(obs, self._follow(obs), neighbours), out)
            self._event(Event.CLEAR)
            if self.phase is not Phase.SEARCH:  # back to the attack or the escape it came from
                return self._decision(obs, self._toward(obs, self._goal(obs)[0], neighbours), out)
        return self._decision(obs, self.search(obs, rng, neighbours), out)

    def _decision(self, obs: Observation, heading: float, out: list[Message]) -> Decision:
        heading = wrap_deg(heading)
        h = math.radians(heading)
        tid = self._target if self._attacking else None
        if tid is not None:
            tx, ty = self.know.tracks[tid].at(obs.step, self.sc.uav_model.step_s)
            out.append(TargetClaim(self.id, obs.step, tid, math.hypot(tx - obs.x_m, ty - obs.y_m)))
        return Decision(heading, obs.x_m + self._d * math.cos(h), obs.y_m + self._d * math.sin(h), self.phase, tid, tuple(out))

    # ------------------------------------------------------------------ hooks

    _escape_goal: tuple[float, float] = (0.0, 0.0)

    def _update_maps(self, obs: Observation, neighbours) -> None:
        """Per-step map bookkeeping (hook)."""

    def _phase_events(self, obs: Observation) -> None:
        """Planner-specific phase events before the decision (hook)."""

    @abstractmethod
    def search(self, obs: Observation, rng: np.random.Generator, neighbours) -> float:
        """The heading (deg, ccw from east) this planner's search wants for the next step, made
        safe (:meth:`safest`); ``neighbours`` are the Eq. 14 predictions of this step."""

    @property
    def keepouts(self):
        """The keep-out circles known so far (each sensed threat widened by the threat margin)."""
        return self.know.keepouts.values()

    def _evaluate(self, obs: Observation, headings_deg: np.ndarray, neighbours) -> Safety:
        return evaluate(self.limits, self.keepouts, obs.x_m, obs.y_m, headings_deg, neighbours)

    def _toward(self, obs: Observation, desired_deg: float, neighbours) -> float:
        return toward(self.limits, self.keepouts, obs, desired_deg, neighbours)

    def candidate_headings(self, obs: Observation) -> np.ndarray:
        """The headings the next step can take: the current one turned by the scenario's
        candidate offsets within +-phi_max (deg)."""
        return obs.heading_deg + self._offsets

    def safest(self, obs: Observation, headings_deg: np.ndarray, preference: np.ndarray, neighbours) -> float:
        """Of ``headings_deg``, the one with the highest ``preference`` among the safest (in the
        area, out of every keep-out, clear of the neighbours by d_min, with a way on)."""
        return float(headings_deg[pick(self._evaluate(obs, headings_deg, neighbours), preference)])
