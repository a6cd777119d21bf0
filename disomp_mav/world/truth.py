"""Ground truth of a mission: target motion, sensing and strikes, the one copy.

The kinematic simulator and the SITL world both run this, so that a scenario means the same
in both: targets move one scenario step at a time (``d_T = V_T * step_s``), random movers
turn by a uniform draw each step, and targets reflect or stop at the area's edge; a UAV
senses the live targets within R_S and the threats within ``lambda * R_T + threat_sense_m``;
a strike destroys a live target within R_A, once.

Frame: local metres (x east, y north) from the area's south-west corner; headings in
degrees counter-clockwise from east.

Between two steps, :meth:`TargetTruth.state_at` gives where the targets are a fraction of
the step on, moving along the step's heading, so a world that runs in continuous time sees
them move smoothly and meets the kinematic positions exactly at every step boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..scenario import Scenario, Threat

__all__ = ["TargetTruth", "TargetState", "sensed_threats"]


@dataclass(frozen=True)
class TargetState:
    """Positions (m), headings (deg) and speeds (m/s) of every target, by index."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray


def sensed_threats(sc: Scenario, x_m: float, y_m: float) -> list[Threat]:
    """The threats a UAV at (x, y) senses: within ``lambda * R_T + threat_sense_m``."""
    m = sc.uav_model
    return [t for t in sc.threat if math.hypot(x_m - t.x_m, y_m - t.y_m) <= t.radius_m * m.threat_margin_ratio + m.threat_sense_m]


class TargetTruth:
    """The targets of a scenario, moved with draws from ``rng``."""

    def __init__(self, sc: Scenario, rng: np.random.Generator):
        t = sc.target
        self.ids = [x.id for x in t]
        self._index = {tid: i for i, tid in enumerate(self.ids)}
        self.x = np.array([x.x_m for x in t], dtype=float)
        self.y = np.array([x.y_m for x in t], dtype=float)
        self.heading = np.array([x.heading_deg for x in t], dtype=float)
        self.value = np.array([x.value for x in t], dtype=float)
        self.random = np.array([x.motion == "random" for x in t], dtype=bool)
        self.speed = np.full(len(t), sc.target_model.speed_mps)
        self.alive = np.ones(len(t), dtype=bool)
        self.steps = 0
        self._sc, self._rng = sc, rng
        self._pending: np.ndarray | None = None  # this step's headings, once drawn

    def index(self, target_id: int) -> int | None:
        return self._index.get(target_id)

    # ------------------------------------------------------------------ motion

    def _step_heading(self) -> np.ndarray:
        """The headings of the step now under way (random movers' turns drawn once)."""
        if self._pending is None:
            turn = self._sc.target_model.random_turn_deg
            draws = self._rng.uniform(-turn, turn, len(self.ids))  # drawn every step, used where random
            self._pending = np.where(self.random, self.heading + draws, self.heading)
        return self._pending

    def _displaced(self, frac: float):
        """Positions, headings and speeds ``frac`` (0..1) of the way through this step."""
        sc = self._sc
        heading = self._step_heading()
        h = np.radians(heading)
        step = self.speed * sc.uav_model.step_s * self.alive * frac
        x, y = self.x + step * np.cos(h), self.y + step * np.sin(h)
        w, hgt = sc.area.width_m, sc.area.height_m
        speed = self.speed
        if sc.target_model.border == "reflect":
            hx = (x < 0) | (x > w)
            x = np.where(x < 0, -x, np.where(x > w, 2 * w - x, x))
            heading = np.where(hx, 180.0 - heading, heading)
            hy = (y < 0) | (y > hgt)
            y = np.where(y < 0, -y, np.where(y > hgt, 2 * hgt - y, y))
            heading = np.where(hy, -heading, heading)
        else:  # stop at the edge
            out = (x < 0) | (x > w) | (y < 0) | (y > hgt)
            speed = np.where(out, 0.0, speed)
            x, y = np.clip(x, 0, w), np.clip(y, 0, hgt)
        return x, y, (heading + 180.0) % 360.0 - 180.0, speed

    def move(self) -> None:
        """Advance one whole step."""
        self.x, self.y, self.heading, self.speed = self._displaced(1.0)
        self._pending = None
        self.steps += 1

    def state_at(self, frac: float) -> TargetState:
        """Where the targets are ``frac`` (0..1) of the way through the current step."""
        if frac <= 0.0:
            return TargetState(self.x, self.y, self.heading, self.speed)
        x, y, heading, speed = self._displaced(min(frac, 1.0))
        return TargetState(x, y, heading, speed)

    # ------------------------------------------------------------------ sensing and strikes

    def seen_from(self, x_m: float, y_m: float, radius_m: float, state: TargetState | None = None) -> list[int]:
        """Indices of live targets within ``radius_m`` of the point."""
        s = state or self.state_at(0.0)
        d2 = (s.x - x_m) ** 2 + (s.y - y_m) ** 2
        return [int(i) for i in np.flatnonzero(self.alive & (d2 <= radius_m * radius_m))]

    def strike(self, target_id: int, x_m: float, y_m: float, radius_m: float, state: TargetState | None = None) -> bool:
        """A strike from (x, y) on ``target_id``: True, and the target is destroyed, when it
        is alive and within ``radius_m``; False otherwise (and nothing changes)."""
        i = self.index(target_id)
        if i is None or not self.alive[i]:
            return False
        s = state or self.state_at(0.0)
        if math.hypot(s.x[i] - x_m, s.y[i] - y_m) > radius_m:
            return False
        self.alive[i] = False
        return True
