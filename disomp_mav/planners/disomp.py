"""DISOMP, the paper's planner: ant-colony search over a pheromone map and a coverage map
of its own (Sec. 3.2), with the attack, avoidance and safety filter of the base Agent."""

from __future__ import annotations

import numpy as np

from ..paper.aco import PheromoneMap, choose_candidate, local_kernel, transition_scores
from ..paper.avoid import KeepOut
from ..paper.comm import StateReport
from ..grid import CoverageMap, Grid
from .phases import Event, Phase
from ..scenario import Scenario
from .base import Agent, Observation
from .safety import choose


class DisompAgent(Agent):
    """DISOMP: ACO search over a pheromone and a coverage map of its own (Sec. 3.2)."""

    planner = "disomp"

    def __init__(self, uav_id: int, scenario: Scenario, grid: Grid):
        super().__init__(uav_id, scenario, grid)
        aco = scenario.aco
        self.tau = PheromoneMap(grid, aco.initial_pheromone)
        self.coverage = CoverageMap(grid, scenario.uav_model.detect_radius_m)
        self._kernel = local_kernel(aco.local_radius_m / grid.cell_m, aco.local_attenuation, max(grid.nx, grid.ny))
        self._stalled_steps = 0
        self._last_step: int | None = None

    def _heard(self, report: StateReport) -> None:
        self.coverage.mark(report.x_m, report.y_m)

    def _threat_found(self, keepout: KeepOut) -> None:
        # Cells deeper inside the keep-out than the sensor reaches from outside the
        # avoidance orbit can never be searched: count them as searched so that neither
        # eta nor the escape rule chases them.
        g = self.grid
        r = keepout.radius_m + 0.5 * self._d - self.sc.uav_model.detect_radius_m
        if r <= 0.0:
            return
        ys, xs = np.ogrid[: g.ny, : g.nx]
        inside = ((xs + 0.5) * g.cell_m - keepout.x_m) ** 2 + ((ys + 0.5) * g.cell_m - keepout.y_m) ** 2 <= r * r
        self.coverage.count += int(np.count_nonzero(inside & ~self.coverage.covered))
        self.coverage.covered |= inside

    def _update_maps(self, obs: Observation, neighbours) -> None:
        new = self.coverage.mark(obs.x_m, obs.y_m)
        self._stalled_steps = 0 if new or self.phase is not Phase.SEARCH else self._stalled_steps + 1
        # Eq. 15-16 around every known UAV: this one and its neighbours as predicted (Eq. 14).
        self.tau.local_update(*self.grid.cell_of(obs.x_m, obs.y_m), self._kernel)
        for nb in neighbours:
            self.tau.local_update(*self.grid.cell_of(nb.x_m, nb.y_m), self._kernel)
        aco = self.sc.aco
        if obs.step > 0 and obs.step % aco.global_interval_steps == 0:
            self.tau.global_update(aco.uncertainty_f, aco.global_update)

    def _phase_events(self, obs: Observation) -> None:
        if self.phase is Phase.SEARCH and self._stalled_steps >= self.sc.aco.stall_steps:
            goal = self.coverage.nearest_unsearched(obs.x_m, obs.y_m)
            if goal is not None:
                self._escape_goal = goal
                self._event(Event.STALLED)
            self._stalled_steps = 0
        elif self.phase is Phase.ESCAPE or (self.phase is Phase.AVOID and self._resume is Phase.ESCAPE):
            if self.coverage.covered[self.grid.cell_of(*self._escape_goal)[::-1]]:
                if self.phase is Phase.AVOID:
                    self._resume = Phase.SEARCH
                self._event(Event.REACHED)

    def search(self, obs: Observation, rng: np.random.Generator, neighbours) -> float:
        heads = obs.heading_deg + self._offsets
        hr = np.radians(heads)
        xs, ys = obs.x_m + self._d * np.cos(hr), obs.y_m + self._d * np.sin(hr)
        cells = [self.grid.cell_of(float(a), float(b)) for a, b in zip(xs, ys)]
        aco = self.sc.aco
        eta = self.coverage.unsearched_share(cells) + aco.heuristic_floor
        scores = transition_scores(self.tau.at(cells), eta, aco.alpha, aco.beta)
        ev = self._evaluate(obs, heads, neighbours)
        return float(heads[choose(ev, lambda mask: choose_candidate(scores, mask, rng, aco.exploration_prob))])
