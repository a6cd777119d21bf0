"""The base of every planner: one Agent per UAV, deciding its next step from what it observes.

An agent knows only what its own sensor shows it (:class:`Observation`) and what arrives
from other UAVs as messages (:mod:`disomp_mav.paper.comm`). Each step it returns a
:class:`Decision`: the heading for the next step of length d, at most phi_max from the
current heading, the target it attacks, and the messages it sends.

All agents share the attack module, the threat avoidance, target claims and the safety
filter, which keeps every step inside the area, out of every known keep-out, at least
d_min from where neighbours can be, and *viable*: from the new pose one of the two
max-turn circles is clear, so a safe next step always exists. Planners differ in how they
search (:meth:`Agent.search`): the built-in ones are the other modules of this package.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from ..paper.attack import clamp_turn, pa_heading
from ..paper.avoid import KeepOut, avoidance_path, first_blocking, must_avoid
from ..paper.comm import Message, NeighbourTable, StateReport, StepIntent, TargetClaim, TargetDestroyed
from ..geometry import heading_to, wrap_deg
from ..grid import Grid
from .phases import Event, Phase, next_phase
from ..scenario import Scenario

__all__ = [
    "TargetSighting",
    "ThreatSighting",
    "Observation",
    "Decision",
    "Agent",
]


@dataclass(frozen=True)
class TargetSighting:
    """A target inside the sensor radius: where it is and how it moves."""

    id: int
    x_m: float
    y_m: float
    heading_deg: float
    speed_mps: float
    value: float


@dataclass(frozen=True)
class ThreatSighting:
    """A threat within sensing range: centre and true radius R_T."""

    id: int
    x_m: float
    y_m: float
    radius_m: float


@dataclass(frozen=True)
class Observation:
    """What one UAV has at the start of a step."""

    step: int
    x_m: float
    y_m: float
    heading_deg: float
    targets: tuple[TargetSighting, ...] = ()
    threats: tuple[ThreatSighting, ...] = ()
    messages: tuple[Message, ...] = ()
    destroyed: tuple[int, ...] = ()  # targets this UAV's strikes destroyed (the world says so)


@dataclass(frozen=True)
class Decision:
    heading_deg: float
    x_m: float
    y_m: float
    phase: Phase
    attack_target: int | None
    messages: tuple[Message, ...] = ()


@dataclass
class _Track:
    """A target as this agent last saw it."""

    sighting: TargetSighting
    step: int

    def at(self, step: int, step_s: float) -> tuple[float, float]:
        s = self.sighting
        ahead = (step - self.step) * s.speed_mps * step_s
        h = math.radians(s.heading_deg)
        return s.x_m + ahead * math.cos(h), s.y_m + ahead * math.sin(h)


@dataclass
class _Knowledge:
    tracks: dict[int, _Track] = field(default_factory=dict)
    destroyed: set[int] = field(default_factory=set)
    claims: dict[int, TargetClaim] = field(default_factory=dict)
    keepouts: dict[int, KeepOut] = field(default_factory=dict)


WAIT_MAX_STEPS = 100  # a target inside a keep-out is waited for when it comes out within this many steps
_CLOSE_STEPS = 3.0  # a neighbour nearer than d_min plus twice its reach in this many steps is not closed on
_SEPARATION_TIMES = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)  # in steps


@dataclass(frozen=True)
class _Safety:
    """Per candidate heading: how safe a step it is (see Agent._evaluate)."""

    ok: np.ndarray       # inside the area, out of keep-outs, viable
    room: np.ndarray     # signed clearance of the step's end from the area's edge and the keep-outs (m)
    m1: np.ndarray       # separation margin over this step (m)
    two: np.ndarray      # best margin of a safe second step (m)
    m4: np.ndarray       # margin over four straight steps (m)
    escape: np.ndarray   # a clear max-turn circle away from neighbours
    opening: np.ndarray  # not closing on a near neighbour
    roomy: np.ndarray    # both max-turn circles clear, where a neighbour is near


def _reach(steps: float) -> float:
    """How far, in spreads, a UAV can be from its straight-on prediction ``steps`` ahead.

    One step of turning moves its end point by at most one spread (2 d sin(phi_max / 2))
    and turns the rest of the straight-on line by as much, so the bound r obeys
    r(s) >= s + r(s - 1) with r(s) = s for s <= 1: r(s) = sum of (s - k) over k < s. Each
    disk holds the next step's disks whatever the UAV does meanwhile, which is what lets a
    candidate with a separated second step keep a separated first step at the next
    decision.
    """
    if steps <= 0.0:
        return 0.0
    return sum(steps - k for k in range(math.ceil(steps)))


def _neighbour_at(nb, t: float, step_m: float, spread_m: float) -> tuple[float, float, float]:
    """Where a neighbour is ``t`` steps from now if it flies straight on, and how far from
    there it can be (see :func:`_reach`).

    A committed next step (its intent, heard in this step's earlier slots) is exact for
    the first step; a committed step for now, heard late, is where it is now; otherwise
    the latest report, predicted by Eq. 14, is as uncertain as its age plus ``t`` steps of
    turning make it.
    """
    if nb.next_xy is not None:
        nx1, ny1 = nb.next_xy
        if t <= 1.0:
            return nb.x_m + t * (nx1 - nb.x_m), nb.y_m + t * (ny1 - nb.y_m), 0.0
        h = math.radians(nb.next_heading_deg)
        return nx1 + (t - 1.0) * step_m * math.cos(h), ny1 + (t - 1.0) * step_m * math.sin(h), _reach(t - 1.0) * spread_m
    if nb.now_xy is not None:
        h = math.radians(nb.now_heading_deg)
        return nb.now_xy[0] + t * step_m * math.cos(h), nb.now_xy[1] + t * step_m * math.sin(h), _reach(t) * spread_m
    h = math.radians(nb.heading_deg)
    return nb.x_m + t * step_m * math.cos(h), nb.y_m + t * step_m * math.sin(h), _reach(nb.age_steps + t) * spread_m


class Agent(ABC):
    """The parts every planner shares; a planner subclasses it and provides :meth:`search`
    (the heading its search wants). Ingest, target choice, the attack, avoidance, claims and
    the safety filter are this class's: a planner of its own (docs/planners.md) gets them all."""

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
        self._offsets = np.linspace(-self._phi, self._phi, scenario.aco.candidate_headings)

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

    # ------------------------------------------------------------------ safety filter

    def _hard(self, x, y, nx, ny, hr, circles: bool = False):
        """Steps (x, y) -> (nx, ny) at heading ``hr`` (radians) that stay in the area, out
        of every keep-out, and end at a viable pose; arrays broadcast. With ``circles``,
        also the centres of the clear max-turn circles (NaN where not clear)."""
        d, rho, phi = self._d, self._rho, math.radians(self._phi)
        w, h = self.sc.area.width_m, self.sc.area.height_m
        mg = self.sc.uav_model.track_margin_m
        ok = (nx >= mg) & (nx <= w - mg) & (ny >= mg) & (ny <= h - mg)
        # Centres of the max-turn circles through the new pose (left, right).
        al, ar = hr + phi / 2 + math.pi / 2, hr - phi / 2 - math.pi / 2
        lx, ly = nx + rho * np.cos(al), ny + rho * np.sin(al)
        rx, ry = nx + rho * np.cos(ar), ny + rho * np.sin(ar)
        rm = rho + mg
        left = (lx >= rm) & (lx <= w - rm) & (ly >= rm) & (ly <= h - rm)
        right = (rx >= rm) & (rx <= w - rm) & (ry >= rm) & (ry <= h - rm)
        for t in self.know.keepouts.values():
            # Segment from the UAV to each candidate, against the keep-out circle.
            dx, dy = nx - x, ny - y
            tt = np.clip(((t.x_m - x) * dx + (t.y_m - y) * dy) / (d * d), 0.0, 1.0)
            ok = ok & (np.hypot(x + tt * dx - t.x_m, y + tt * dy - t.y_m) >= t.radius_m + mg)
            left = left & (np.hypot(lx - t.x_m, ly - t.y_m) >= t.radius_m + rm)
            right = right & (np.hypot(rx - t.x_m, ry - t.y_m) >= t.radius_m + rm)
        if circles:
            return ok & (left | right), [(np.where(left, lx, np.nan), ly), (np.where(right, rx, np.nan), ry)]
        return ok & (left | right)

    def _evaluate(self, obs: Observation, headings_deg: np.ndarray, neighbours):
        """How safe each candidate heading is, as a :class:`_Safety`.

        Separation is judged against where a neighbour can be: its committed next step
        when its intent was heard in an earlier slot of this step, else its Eq. 14
        prediction widened by how far it can turn (:func:`_reach`). Beyond the margin
        over this step, a candidate is better when some safe second step keeps d_min from
        everywhere the neighbour can reach in two, when one of its max-turn circles stays
        clear of the neighbour, when it does not close on a neighbour within d_min and
        twice its three-step reach, when both its max-turn circles are clear of the area's
        edge and the keep-outs (where it may meet a neighbour: a UAV in a notch has one way
        out), and when
        flying straight on for four steps would not close on the neighbour flying straight
        on: so that converging UAVs turn apart early, before the area's edge or a threat
        leaves them no room.
        """
        d, phi = self._d, math.radians(self._phi)
        x, y = obs.x_m, obs.y_m
        hr = np.radians(headings_deg)
        nx, ny = x + d * np.cos(hr), y + d * np.sin(hr)
        ok, circles = self._hard(x, y, nx, ny, hr, circles=True)
        room = self._room(nx, ny)
        n = len(headings_deg)
        m1 = np.full(n, np.inf)
        m4 = np.full(n, np.inf)
        spread = 2.0 * d * math.sin(phi / 2.0)
        dmin = self.sc.uav_model.min_separation_m
        near = [nb for nb in neighbours
                if math.hypot(nb.x_m - x, nb.y_m - y) <= 8.0 * d + dmin + (nb.age_steps + 1) * spread]
        if not near:
            return _Safety(ok, room, m1, np.full(n, np.inf), m4, np.ones(n, bool), np.ones(n, bool), np.ones(n, bool))
        h2 = hr[:, None] + np.radians(self._offsets)[None, :]
        n2x, n2y = nx[:, None] + d * np.cos(h2), ny[:, None] + d * np.sin(h2)
        second = self._hard(nx[:, None], ny[:, None], n2x, n2y, h2)
        slack2 = np.full(second.shape, np.inf)
        # An escape circle (a clear max-turn circle) that also keeps d_min from where the
        # neighbour will be next: a pose that has one need not fly into a corner it shares.
        rho = self._rho
        escape = np.zeros(n, bool)
        # Not closing in on a neighbour that is already near (1.9 km for a 200 m step and
        # 45 deg) keeps two UAVs from squeezing each other into a corner in the first place.
        opening = np.ones(n, bool)
        close_m = dmin + 2.0 * _reach(_CLOSE_STEPS) * spread
        for nb in near:
            gx, gy = nb.now_xy or (nb.x_m, nb.y_m)
            gap = math.hypot(gx - x, gy - y)
            if gap < close_m:
                qx, qy, _ = _neighbour_at(nb, 1.0, d, spread)
                opening &= np.hypot(nx - qx, ny - qy) >= gap
        for cx, cy in circles:
            clear = ~np.isnan(cx)
            for nb in near:
                qx, qy, unc = _neighbour_at(nb, 1.0, d, spread)
                clear &= np.hypot(np.nan_to_num(cx) - qx, cy - qy) >= rho + dmin + unc
            escape |= clear
        for nb in near:
            for t in _SEPARATION_TIMES:
                px, py = x + t * (nx - x), y + t * (ny - y)
                qx, qy, unc = _neighbour_at(nb, t, d, spread)
                dist = np.hypot(px - qx, py - qy)
                if t <= 1.0:
                    np.minimum(m1, dist - unc - dmin, out=m1)
                else:  # both fly straight on: the neighbour's spread is that of one step
                    np.minimum(m4, dist - _neighbour_at(nb, 1.0, d, spread)[2] - dmin, out=m4)
            for t in (1.25, 1.5, 1.75, 2.0):
                px, py = nx[:, None] + (t - 1.0) * (n2x - nx[:, None]), ny[:, None] + (t - 1.0) * (n2y - ny[:, None])
                qx, qy, unc = _neighbour_at(nb, t, d, spread)
                np.minimum(slack2, np.hypot(px - qx, py - qy) - unc - dmin, out=slack2)
        # The best second step's margin: >= 0 when some safe second step keeps d_min.
        two = np.max(np.where(second, slack2, -np.inf), axis=1)
        roomy = ~np.isnan(circles[0][0]) & ~np.isnan(circles[1][0])
        return _Safety(ok, room, m1, two, np.minimum(m1, m4), escape, opening, roomy)

    def _room(self, nx, ny) -> np.ndarray:
        """Signed clearance (m) of the points from the area's edge and every known keep-out."""
        w, h = self.sc.area.width_m, self.sc.area.height_m
        room = np.minimum(np.minimum(nx, w - nx), np.minimum(ny, h - ny))
        for t in self.know.keepouts.values():
            room = np.minimum(room, np.hypot(nx - t.x_m, ny - t.y_m) - t.radius_m)
        return room

    def _choose(self, ev, pick) -> int:
        """Apply ``pick(mask)`` to the strictest tier of candidates that has any.

        Tiers: safe this step with a separated safe second step, an escape circle, not
        closing on a near neighbour, room over four straight steps and both max-turn
        circles clear (no notch between threats, no corner, that a neighbour may be forced
        out of the other way); the same with one circle clear. Past those a neighbour is
        in conflict, and the planner's own preference no longer counts: in the tiers
        without the four steps, without the closing test and with a separated second step
        only, the candidate with the most room over four straight steps is taken, so that
        both UAVs of a conflict turn away from each other as hard as they can, step after
        step, instead of each zig-zagging on the other's last heading; past those, the
        candidate with the most room over two steps, then over one; with no safe candidate,
        the one that ends furthest inside the area and outside the keep-outs.
        """
        safe = ev.ok & (ev.m1 >= 0.0)
        two = safe & (ev.two >= 0.0)
        best = two & ev.escape & ev.opening & (ev.m4 >= 0.0)
        for mask in (best & ev.roomy, best):
            if mask.any():
                return pick(mask)
        for mask, room in ((two & ev.escape & ev.opening, ev.m4), (two & ev.escape, ev.m4), (two, ev.m4),
                           (safe, ev.two), (ev.ok, ev.m1)):
            if mask.any():
                idx = np.flatnonzero(mask)
                return int(idx[np.argmax(room[idx])])
        # No safe step at all: the invariant cannot break where UAVs fly their steps exactly
        # (the kinematic simulator), but an aircraft's tracking error can carry it over the
        # area's edge or into a keep-out's margin. Head back in, the fastest way there is.
        return int(np.argmax(ev.room))

    def _pick(self, ev, preference: np.ndarray) -> int:
        """Best candidate by ``preference`` (higher first) in the safest tier that has one."""

        def best(mask):
            idx = np.flatnonzero(mask)
            return int(idx[np.argmax(preference[idx])])

        return self._choose(ev, best)

    def _toward(self, obs: Observation, desired_deg: float, neighbours) -> float:
        """The safe heading closest to ``desired_deg`` (clamped to the turn limit first)."""
        want = clamp_turn(obs.heading_deg, desired_deg, self._phi)
        heads = np.concatenate([[want], obs.heading_deg + self._offsets])
        ev = self._evaluate(obs, heads, neighbours)
        pref = -np.abs((heads - want + 180.0) % 360.0 - 180.0)
        return float(heads[self._pick(ev, pref)])

    # ------------------------------------------------------------------ attack

    def _inside(self, x: float, y: float) -> bool:
        return any(math.hypot(x - c.x_m, y - c.y_m) < c.radius_m for c in self.know.keepouts.values())

    def _passage(self, tr: _Track, from_s: float) -> tuple[float, float] | None:
        """The first stretch of the track, ``from_s`` metres on from its sighting or later,
        that lies inside keep-outs: (entry, exit) in metres along it; None if none."""
        s0 = tr.sighting
        h = math.radians(s0.heading_deg)
        ux, uy = math.cos(h), math.sin(h)
        spans = []
        for c in self.know.keepouts.values():
            fx, fy = s0.x_m - c.x_m, s0.y_m - c.y_m
            b = fx * ux + fy * uy
            disc = b * b - (fx * fx + fy * fy - c.radius_m * c.radius_m)
            if disc > 0.0:
                root = math.sqrt(disc)
                a, z = -b - root, -b + root
                if z > from_s:
                    spans.append((max(a, from_s), z))
        if not spans:
            return None
        spans.sort()
        enter, leave = spans[0]
        for a, z in spans[1:]:  # overlapping keep-outs make one stretch
            if a <= leave:
                leave = max(leave, z)
        return enter, leave

    def _exit(self, tr: _Track, step: int) -> tuple[int, float, float] | None:
        """For a target predicted inside a keep-out at ``step``: the first step at which its
        straight track has left the keep-outs, and where it is then; None when it leaves the
        area first or does not move."""
        s0 = tr.sighting
        v = s0.speed_mps * self.sc.uav_model.step_s  # metres per step
        if v <= 0.0:
            return None
        span = self._passage(tr, (step - tr.step) * v)
        if span is None:
            return None
        k = tr.step + math.ceil(span[1] / v + 1e-9)
        x, y = tr.at(k, self.sc.uav_model.step_s)
        if not (0.0 <= x <= self.sc.area.width_m and 0.0 <= y <= self.sc.area.height_m) or self._inside(x, y):
            return None
        return k, x, y

    def _aim(self, tid: int, step: int) -> tuple[float, float, bool]:
        """Where to go for target ``tid``: its predicted position, or, while it is inside a
        keep-out, where its track will leave it (True)."""
        tr = self.know.tracks[tid]
        tx, ty = tr.at(step, self.sc.uav_model.step_s)
        if self._inside(tx, ty):
            out = self._exit(tr, step)
            if out is not None:
                return out[1], out[2], True
        return tx, ty, False

    def _age(self, tr: _Track, step: int) -> float:
        """Steps since the target was last where a sensor could see it: since its sighting,
        less the steps its track spent inside keep-outs (no sensor looks there)."""
        v = tr.sighting.speed_mps * self.sc.uav_model.step_s
        age = step - tr.step
        if v <= 0.0 or not self.know.keepouts:
            return age
        span = self._passage(tr, 0.0)
        if span is None:
            return age
        hidden = (min(span[1], age * v) - min(span[0], age * v)) / v
        return age - max(0.0, hidden)

    def _choose_target(self, obs: Observation) -> int | None:
        """Keep the current target while it is valid; else the best unclaimed one. A target
        inside a keep-out stays a target while its track is predicted to leave the keep-out
        within ``WAIT_MAX_STEPS``: the UAV waits for it where it comes out, and the time it
        would wait counts as distance."""
        k, step = self.know, obs.step
        step_s = self.sc.uav_model.step_s
        valid = {}
        for tid, tr in k.tracks.items():
            if tid in k.destroyed:
                continue
            tx, ty = tr.at(step, step_s)
            wait_m = 0.0
            if self._inside(tx, ty):
                out = self._exit(tr, step)
                if out is None or out[0] - step > WAIT_MAX_STEPS:
                    continue  # it cannot be reached, or not soon
                tx, ty = out[1], out[2]
                wait_m = (out[0] - step) * self._d
            elif self._age(tr, step) > self._track_timeout:
                continue
            dist = math.hypot(tx - obs.x_m, ty - obs.y_m)
            claim = k.claims.get(tid)
            if claim is not None and claim.uav != self.id and step - claim.step <= self._track_timeout:
                if (claim.cost_m, claim.uav) < (dist, self.id):
                    continue
            valid[tid] = tr.sighting.value / (max(dist, wait_m) + self._d)
        if self._target in valid:
            return self._target
        if not valid:
            return None
        return max(valid, key=lambda t: (valid[t], -t))

    def _attack_heading(self, obs: Observation, tid: int) -> tuple[float, tuple[float, float]]:
        tr = self.know.tracks[tid]
        ax, ay, waiting = self._aim(tid, obs.step)
        if waiting:  # it is inside a keep-out: go where it will come out
            return heading_to(obs.x_m, obs.y_m, ax, ay), (ax, ay)
        cmd = pa_heading(obs.x_m, obs.y_m, self.sc.uav_model.speed_mps, ax, ay, tr.sighting.heading_deg, tr.sighting.speed_mps)
        return cmd.heading_deg, (ax, ay)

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

    def candidate_headings(self, obs: Observation) -> np.ndarray:
        """The headings the next step can take: the current one turned by the scenario's
        candidate offsets within +-phi_max (deg)."""
        return obs.heading_deg + self._offsets

    def safest(self, obs: Observation, headings_deg: np.ndarray, preference: np.ndarray, neighbours) -> float:
        """Of ``headings_deg``, the one with the highest ``preference`` among the safest (in the
        area, out of every keep-out, clear of the neighbours by d_min, with a way on)."""
        return float(headings_deg[self._pick(self._evaluate(obs, headings_deg, neighbours), preference)])
