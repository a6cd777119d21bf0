"""``front``: DISOMP+ whose team, when it can sweep the area about once, moves one sweep
front across it; DISOMP+'s own search before a UAV joins the front's plan and after its
strip is done.

Targets move at a tenth of the UAVs' speed in straight lines, so ground swept is refilled
from every edge where it meets ground not swept, at about v_T / pi per metre of that edge;
a front that moves on faster than the targets, with the ground behind it swept, loses
none. The team cuts the area into one strip per UAV, in the order of the UAVs' starts
along the cut (so that each flies to the strip nearest it), and every UAV flies short
lanes across its strip, 2 R_S apart, from the same edge of the area toward the other: the
strips' fronts move as one edge, about 1.2 km per lane, faster than the targets for
strips up to 10 km wide. Which way the area is cut and which edge the front leaves from
are what takes the team's UAVs the least flying to their first lanes, worked out by each
UAV alike from the scenario's starts, so no message is needed to agree on them.

The team is this UAV, every neighbour heard lately and every UAV due that has not been
heard yet (as Scan-Search's). "Lately" is longer where the link loses more: a neighbour is
lost when unheard for as long as a live one would be only once in 10^5 (from the share of
reports heard so far), and at least the neighbour timeout. When the team changes, the
area is cut again among it; waypoints whose footprint the belief map holds as swept
(by anyone) are passed by, so the new strips are not swept twice.

The front is flown when the team can sweep the area 0.75 to 1.65 times in the mission's
steps (three to five UAVs on the paper's area): with fewer, turning at the lanes' ends
costs more than DISOMP+ loses to the refill; with more, DISOMP+ sweeps all of it anyway.
Attack, avoidance, claims and the safety filter are the shared ones.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import heading_to
from ..grid import Grid
from ..paper.comm import StateReport
from ..scenario import Scenario
from .base import Observation
from .disomp_plus import DisompPlusAgent
from .phases import Event

__all__ = ["FrontAgent", "sweep_capacity"]


def sweep_capacity(sc: Scenario) -> float:
    """How many times the UAVs' footprints (2 R_S wide) can sweep the area in the scenario's
    steps, each UAV from its join step."""
    m = sc.uav_model
    swath = 2.0 * m.detect_radius_m * m.step_m
    flown = sum(max(0, sc.steps - u.join_step) for u in sc.uav)
    return swath * flown / (sc.area.width_m * sc.area.height_m)


class FrontAgent(DisompPlusAgent):
    """front: the team's sweep front over DISOMP+ (module docstring)."""

    planner = "front"
    capacity_range = (0.75, 1.65)   # the sweep capacities at which the front is flown
    waypoint_m = 400.0              # lanes are followed through points this far apart
    swept_share = 0.3               # a point is swept when its footprint holds less of the start's mass
    lost_chance = 1e-5              # a live neighbour unheard this long happens this seldom

    def __init__(self, uav_id: int, scenario: Scenario, grid: Grid):
        super().__init__(uav_id, scenario, grid)
        lo, hi = self.capacity_range
        self.sweeping = lo <= sweep_capacity(scenario) <= hi
        self._heard_of: dict[int, list[float]] = {}   # uav: [first report step, last, reports]
        self._team: tuple[int, ...] | None = None
        self._cut: tuple[int, int] | None = None       # (axis, direction) of the team's front
        self._waypoints: list[tuple[float, float]] = []
        self._wp = 0
        self._full_mass = self.belief.footprint_mass(scenario.area.width_m / 2, scenario.area.height_m / 2)   # at the start

    # ------------------------------------------------------------------ the team

    def _heard(self, report: StateReport) -> None:
        super()._heard(report)
        h = self._heard_of.setdefault(report.uav, [report.step, report.step, 0])
        h[1] = max(h[1], report.step)
        h[2] += 1

    def lost_after_steps(self) -> int:
        """How long a neighbour may go unheard before it is taken as lost: as long as a live
        one would be once in ``1 / lost_chance``, at the share of reports heard so far, within
        one to five neighbour timeouts; three before any report is heard."""
        base = self.sc.comm.neighbour_timeout_steps
        heard = sum(n for _, _, n in self._heard_of.values())
        span = sum(last - first + 1 for first, last, _ in self._heard_of.values())
        if heard == 0:
            return 3 * base
        p = min(1.0, heard / span)
        if p >= 0.999:
            return base
        return int(min(5 * base, max(base, math.ceil(math.log(self.lost_chance) / math.log(1.0 - p)))))

    def team(self, step: int) -> tuple[int, ...]:
        """The UAVs the area is cut among at ``step``, by id."""
        lost_after = self.lost_after_steps()
        out = {self.id}
        for u in self.sc.uav:
            if u.id != self.id and u.join_step <= step:
                h = self._heard_of.get(u.id)
                if step - (h[1] if h else u.join_step) <= lost_after:
                    out.add(u.id)
        return tuple(sorted(out))

    # ------------------------------------------------------------------ the plan

    def lanes(self, team: tuple[int, ...], uav: int, axis: int, direction: int, x_m: float, y_m: float) -> list[tuple[float, float]]:
        """The waypoints of ``uav``'s strip when the area is cut among ``team`` along ``axis``
        (0: at x, strips north-south; 1: at y) and the front leaves the low edge of the other
        axis (``direction`` 1) or the high one (-1); the first lane is flown from its end
        nearer (x_m, y_m)."""
        w, h = self.sc.area.width_m, self.sc.area.height_m
        rs = self.sc.uav_model.detect_radius_m
        across, along = (w, h) if axis == 0 else (h, w)
        starts = {u.id: (u.x_m, u.y_m) for u in self.sc.uav}
        order = sorted(team, key=lambda i: (starts[i][axis], i))
        k, n = order.index(uav), len(order)
        a0, a1 = across * k / n, across * (k + 1) / n
        inset = min(rs, (a1 - a0) / 2.0)
        lo, hi = a0 + inset, a1 - inset
        rows = max(1, math.ceil(along / (2.0 * rs)))
        vs = [(j + 0.5) * along / rows for j in range(rows)]
        if direction < 0:
            vs.reverse()
        mine = (x_m, y_m)[axis]
        end = lo if abs(mine - lo) <= abs(mine - hi) else hi
        pts: list[tuple[float, float]] = []
        for v in vs:
            other = hi if end == lo else lo
            count = max(1, math.ceil(abs(other - end) / self.waypoint_m))
            pts += [(end + (other - end) * i / count, v) for i in range(count + 1)]
            end = other
        return pts if axis == 0 else [(b, a) for a, b in pts]

    def _choose_cut(self) -> tuple[int, int]:
        """The cut and front edge that take the UAVs starting at step 0 the least flying
        to their first lanes (ties: the first of x then y, low edge then high)."""
        first = [u for u in self.sc.uav if u.join_step == 0] or list(self.sc.uav)
        team = tuple(sorted(u.id for u in first))
        best = None
        for axis in (0, 1):
            for direction in (1, -1):
                cost = 0.0
                for u in first:
                    gx, gy = self.lanes(team, u.id, axis, direction, u.x_m, u.y_m)[0]
                    cost += math.hypot(gx - u.x_m, gy - u.y_m)
                if best is None or cost < best[0] - 1e-6:
                    best = (cost, axis, direction)
        return best[1], best[2]

    def _swept(self, x_m: float, y_m: float) -> bool:
        return self.belief.footprint_mass(x_m, y_m) < self.swept_share * self._full_mass

    # ------------------------------------------------------------------ the search

    def _reads_pull(self) -> bool:
        return not self.sweeping

    def search(self, obs: Observation, rng: np.random.Generator, neighbours) -> float:
        if self.sweeping:
            team = self.team(obs.step)
            if team != self._team:
                self._cut = self._cut or self._choose_cut()
                self._waypoints, self._wp, self._team = self.lanes(team, self.id, *self._cut, obs.x_m, obs.y_m), 0, team
            goal = self._next_waypoint(obs)
            if goal is not None:
                if self._try_avoid(obs, goal):
                    self._event(Event.BLOCKED)
                    return self._toward(obs, self._follow(obs), neighbours)
                return self._toward(obs, heading_to(obs.x_m, obs.y_m, *goal), neighbours)
            self.sweeping = False   # the strip is done: DISOMP+'s search from here on
            self._refresh_pull(obs, neighbours)
        return super().search(obs, rng, neighbours)

    def _next_waypoint(self, obs: Observation) -> tuple[float, float] | None:
        """The strip's next waypoint: those reached, behind the UAV within a turn, inside a
        keep-out, or (seen from afar) swept already are passed by; None when none is left."""
        while self._wp < len(self._waypoints):
            gx, gy = self._waypoints[self._wp]
            dist = math.hypot(gx - obs.x_m, gy - obs.y_m)
            off = abs((math.degrees(math.atan2(gy - obs.y_m, gx - obs.x_m)) - obs.heading_deg + 180.0) % 360.0 - 180.0)
            behind = dist < 2.5 * self._rho + self._d and off > 90.0
            inside = any(math.hypot(gx - t.x_m, gy - t.y_m) < t.radius_m for t in self.keepouts)
            if dist <= self._d or behind or inside or (dist > 3.0 * self._d and self._swept(gx, gy)):
                self._wp += 1
                continue
            return gx, gy
        return None
