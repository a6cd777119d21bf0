"""Scan-Search: a lawnmower over lanes split among the team (re-split as UAVs join or are
lost), and Scan-Full, each UAV sweeping the whole area; the base Agent's attack and safety."""

from __future__ import annotations

import math

import numpy as np

from ..geometry import heading_to
from ..grid import Grid
from .phases import Event
from ..scenario import Scenario
from .base import Agent, Observation


class ScanAgent(Agent):
    """Scan-Search (paper Sec. 4.3): lawnmower lanes spaced by the sensor footprint, made as
    strong as a lawnmower can be.

    The area is cut into one vertical strip of equal area per UAV of the team, in id order:
    itself, every neighbour heard within the neighbour timeout, and every UAV of the scenario
    that is due (joined) but not heard yet, for up to that timeout. So when a UAV joins or is
    lost, the strips are split again and the pattern restarts from where each UAV is. Lanes run north-south,
    2 R_S apart, R_S in from the strip's edges, and are flown boustrophedon from the lane
    nearest the UAV: the first lane from where the UAV meets it to its nearer end (not up
    one half and back down the whole), the lanes beyond it in turn, and the first lane's
    other half last.
    """

    planner = "scan"
    split_first_lane = True

    def __init__(self, uav_id: int, scenario: Scenario, grid: Grid):
        super().__init__(uav_id, scenario, grid)
        self._team: tuple[int, ...] | None = None
        self._ever_heard: set[int] = set()
        self._waypoints: list[tuple[float, float]] = []
        self._wp = 0

    def _plan(self, team: tuple[int, ...], x_m: float, y_m: float) -> None:
        n, k = len(team), team.index(self.id)
        w, h, rs = self.sc.area.width_m, self.sc.area.height_m, self.sc.uav_model.detect_radius_m
        x0, x1 = w * k / n, w * (k + 1) / n
        lanes = [float(v) for v in np.arange(x0 + rs, x1, 2.0 * rs)] or [(x0 + x1) / 2.0]
        lanes[-1] = min(lanes[-1], x1 - rs) if x1 - rs > x0 else lanes[-1]
        if abs(x_m - lanes[-1]) < abs(x_m - lanes[0]):
            lanes.reverse()  # start from the strip's edge nearest the UAV
        ylo, yhi = min(rs, h / 2), max(h - rs, h / 2)
        y_meet = min(max(y_m, ylo), yhi)
        near, far = (ylo, yhi) if y_meet - ylo <= yhi - y_meet else (yhi, ylo)
        if self.split_first_lane:
            pts, end = [(lanes[0], y_meet), (lanes[0], near)], near
        else:  # the whole first lane from its nearer end
            pts, end = [(lanes[0], near), (lanes[0], far)], far
        for lx in lanes[1:]:
            other = yhi if end == ylo else ylo
            pts += [(lx, end), (lx, other)]
            end = other
        if self.split_first_lane:
            pts += [(lanes[0], y_meet), (lanes[0], far)]  # the first lane's other half
        self._waypoints, self._wp, self._team = pts, 0, team

    def search(self, obs: Observation, rng: np.random.Generator, neighbours) -> float:
        heard = {nb.uav for nb in neighbours}
        self._ever_heard |= heard
        timeout = self.sc.comm.neighbour_timeout_steps
        due = {u.id for u in self.sc.uav  # expected, not heard yet, and not overdue
               if u.join_step <= obs.step and u.id not in self._ever_heard and obs.step - u.join_step <= timeout}
        team = tuple(sorted({self.id} | heard | due))
        if team != self._team:
            self._plan(team, obs.x_m, obs.y_m)
        n = len(self._waypoints)
        for _ in range(n):
            gx, gy = self._waypoints[self._wp]
            inside_threat = any(math.hypot(gx - t.x_m, gy - t.y_m) < t.radius_m for t in self.know.keepouts.values())
            if math.hypot(gx - obs.x_m, gy - obs.y_m) > self._d and not inside_threat:
                break
            self._wp = (self._wp + 1) % n
            if self._wp == 0:
                self._waypoints.reverse()  # the pattern done: fly it back
        goal = self._waypoints[self._wp]
        if self._try_avoid(obs, goal):
            self._event(Event.BLOCKED)
            return self._toward(obs, self._follow(obs), neighbours)
        return self._toward(obs, heading_to(obs.x_m, obs.y_m, *goal), neighbours)


class ScanFullAgent(ScanAgent):
    """Scan-Search whose first lane is flown whole from its nearer end, as the paper's was
    read at first: it flies up one half of that lane and back down all of it. Kept beside
    :class:`ScanAgent` so that a planner is compared with both lawnmowers."""

    planner = "scan-full"
    split_first_lane = False
