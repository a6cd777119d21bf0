"""The random walk: a uniformly drawn safe heading change within +-phi_max each step, the
baseline every planner must beat."""

from __future__ import annotations

import numpy as np

from .base import Agent, Observation


class RandomAgent(Agent):
    """Random walk: a uniformly drawn safe heading change within +-phi_max each step."""

    planner = "random"

    def search(self, obs: Observation, rng: np.random.Generator, neighbours) -> float:
        heads = self.candidate_headings(obs)
        return self.safest(obs, heads, rng.random(len(heads)), neighbours)
