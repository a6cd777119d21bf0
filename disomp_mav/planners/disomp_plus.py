"""DISOMP+: search over a belief map of where unseen targets can be, the base Agent's attack,
avoidance, claims and safety filter."""

from __future__ import annotations

import numpy as np

from .belief import BeliefMap
from ..paper.comm import StateReport
from ..grid import Grid
from ..scenario import Scenario
from .base import Agent, Observation
from .safety import hard


class DisompPlusAgent(Agent):
    """disomp+: DISOMP's search made aware of moving targets and of its neighbours.

    A belief map (:class:`disomp_mav.planners.belief.BeliefMap`) holds where targets not yet seen may
    be: every footprint heard of, this UAV's or a neighbour's (its reports), empties its
    cells, and the mass spreads as the targets move. Each step it looks two steps ahead over
    the turn-limited headings and scores each pair by the mass the two footprints newly
    sweep, plus a long-range pull toward mass that no neighbour is nearer to (the map,
    weighted by that split, convolved with exp(-r / 4 km)). The heading with the best pair
    goes through the same safety filter as every planner's; attack, avoidance and claims are
    the shared ones.
    """

    planner = "disomp+"
    pull_length_m = 4000.0
    pull_weight = 0.02
    pull_every_steps = 5
    pull_others_weight = 0.25
    spread = 1.0       # the belief's mass moves at this share of the targets' speed
    turn_share = 0.02

    def __init__(self, uav_id: int, scenario: Scenario, grid: Grid):
        super().__init__(uav_id, scenario, grid)
        m = scenario.uav_model
        self.belief = BeliefMap(scenario.area.width_m, scenario.area.height_m, m.step_m, m.detect_radius_m,
                                self.spread * scenario.target_model.speed_mps * m.step_s, self.turn_share)
        self._last_step: int | None = None
        self._reported: list[tuple[float, float]] = []   # footprints heard of since the last step

    def _heard(self, report: StateReport) -> None:
        self._reported.append((report.x_m, report.y_m))

    def _update_maps(self, obs: Observation, neighbours) -> None:
        if self._reported:  # every footprint heard of, emptied at once, before the mass moves on
            xs, ys = zip(*self._reported)
            self.belief.clear(np.array(xs), np.array(ys))
            self._reported.clear()
        steps = 1 if self._last_step is None else max(0, obs.step - self._last_step)
        for _ in range(steps):
            self.belief.step()
        every = self.pull_every_steps
        refresh = self._last_step is None or obs.step // every != self._last_step // every
        self._last_step = obs.step
        self.belief.clear(obs.x_m, obs.y_m)
        if refresh and self._reads_pull():
            self._refresh_pull(obs, neighbours)

    def _reads_pull(self) -> bool:
        """Whether the search reads the long-range pull this step (hook)."""
        return True

    def _refresh_pull(self, obs: Observation, neighbours) -> None:
        self.belief.refresh_pull(self.pull_length_m, (obs.x_m, obs.y_m), [(nb.x_m, nb.y_m) for nb in neighbours],
                                 self.pull_others_weight)

    def search(self, obs: Observation, rng: np.random.Generator, neighbours) -> float:
        d = self._d
        heads = obs.heading_deg + self._offsets
        hr = np.radians(heads)
        x1, y1 = obs.x_m + d * np.cos(hr), obs.y_m + d * np.sin(hr)
        h2 = hr[:, None] + np.radians(self._offsets)[None, :]
        x2, y2 = x1[:, None] + d * np.cos(h2), y1[:, None] + d * np.sin(h2)
        second_ok = hard(self.limits, self.keepouts, x1[:, None], y1[:, None], x2, y2, h2)
        swept = self.belief.swept_pairs(x1, y1, x2, y2)
        pull = self.belief.pull(x2, y2)
        score = np.where(second_ok, swept + self.pull_weight * pull, -np.inf)
        best = score.max(axis=1)
        best = np.where(np.isfinite(best), best, np.nanmin(np.where(np.isfinite(score), score, np.nan)) - 1.0
                        if np.isfinite(score).any() else 0.0)
        # ties (an empty neighbourhood) are broken at random, so seeds differ
        pref = best + 1e-9 * rng.random(len(best))
        return self.safest(obs, heads, pref, neighbours)
