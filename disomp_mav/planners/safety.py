"""The safety filter every planner's step passes: inside the area, out of every keep-out, d_min
from where the neighbours can be, and viable (a clear max-turn circle from the new pose).

Functions of the pose, the neighbours (Eq. 14 predictions, with intents where heard) and the
keep-outs, under a UAV's :class:`Limits`: :func:`evaluate` says how safe each candidate heading
is, :func:`pick` and :func:`choose` take one from the safest tier, :func:`toward` is the safe
heading nearest a wanted one."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..paper.attack import clamp_turn
from .observation import Observation


_CLOSE_STEPS = 3.0  # a neighbour nearer than d_min plus twice its reach in this many steps is not closed on
_SEPARATION_TIMES = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)  # in steps


@dataclass(frozen=True, eq=False)
class Limits:
    """What the filter knows of a UAV and its area: the step, the turn limit and its circle,
    the area, the track margin, d_min, and the candidate heading offsets."""

    step_m: float
    turn_deg: float            # phi_max
    turn_radius_m: float
    width_m: float
    height_m: float
    margin_m: float            # the track margin kept from the area's edge and the keep-outs
    min_separation_m: float    # d_min
    offsets_deg: np.ndarray    # the candidate heading changes, within +-phi_max

    @classmethod
    def of(cls, scenario) -> Limits:
        m = scenario.uav_model
        offsets = np.linspace(-m.max_turn_deg, m.max_turn_deg, scenario.aco.candidate_headings)
        offsets.setflags(write=False)
        return cls(m.step_m, m.max_turn_deg, m.turn_radius_m, scenario.area.width_m, scenario.area.height_m,
                   m.track_margin_m, m.min_separation_m, offsets)


@dataclass(frozen=True)
class Safety:
    """Per candidate heading: how safe a step it is (see :func:`evaluate`)."""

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


def hard(lim: Limits, keepouts, x, y, nx, ny, hr, circles: bool = False):
    """Steps (x, y) -> (nx, ny) at heading ``hr`` (radians) that stay in the area, out
    of every keep-out, and end at a viable pose; arrays broadcast. With ``circles``,
    also the centres of the clear max-turn circles (NaN where not clear)."""
    d, rho, phi = lim.step_m, lim.turn_radius_m, math.radians(lim.turn_deg)
    w, h = lim.width_m, lim.height_m
    mg = lim.margin_m
    ok = (nx >= mg) & (nx <= w - mg) & (ny >= mg) & (ny <= h - mg)
    # Centres of the max-turn circles through the new pose (left, right).
    al, ar = hr + phi / 2 + math.pi / 2, hr - phi / 2 - math.pi / 2
    lx, ly = nx + rho * np.cos(al), ny + rho * np.sin(al)
    rx, ry = nx + rho * np.cos(ar), ny + rho * np.sin(ar)
    rm = rho + mg
    left = (lx >= rm) & (lx <= w - rm) & (ly >= rm) & (ly <= h - rm)
    right = (rx >= rm) & (rx <= w - rm) & (ry >= rm) & (ry <= h - rm)
    for t in keepouts:
        # Segment from the UAV to each candidate, against the keep-out circle.
        dx, dy = nx - x, ny - y
        tt = np.clip(((t.x_m - x) * dx + (t.y_m - y) * dy) / (d * d), 0.0, 1.0)
        ok = ok & (np.hypot(x + tt * dx - t.x_m, y + tt * dy - t.y_m) >= t.radius_m + mg)
        left = left & (np.hypot(lx - t.x_m, ly - t.y_m) >= t.radius_m + rm)
        right = right & (np.hypot(rx - t.x_m, ry - t.y_m) >= t.radius_m + rm)
    if circles:
        return ok & (left | right), [(np.where(left, lx, np.nan), ly), (np.where(right, rx, np.nan), ry)]
    return ok & (left | right)

def evaluate(lim: Limits, keepouts, x: float, y: float, headings_deg: np.ndarray, neighbours) -> Safety:
    """How safe each candidate heading of a step from (x, y) is, as a :class:`Safety`;
    ``keepouts`` are the known keep-out circles (x_m, y_m, radius_m).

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
    d, phi = lim.step_m, math.radians(lim.turn_deg)
    hr = np.radians(headings_deg)
    nx, ny = x + d * np.cos(hr), y + d * np.sin(hr)
    ok, circles = hard(lim, keepouts, x, y, nx, ny, hr, circles=True)
    room = _room(lim, keepouts, nx, ny)
    n = len(headings_deg)
    m1 = np.full(n, np.inf)
    m4 = np.full(n, np.inf)
    spread = 2.0 * d * math.sin(phi / 2.0)
    dmin = lim.min_separation_m
    near = [nb for nb in neighbours
            if math.hypot(nb.x_m - x, nb.y_m - y) <= 8.0 * d + dmin + (nb.age_steps + 1) * spread]
    if not near:
        return Safety(ok, room, m1, np.full(n, np.inf), m4, np.ones(n, bool), np.ones(n, bool), np.ones(n, bool))
    h2 = hr[:, None] + np.radians(lim.offsets_deg)[None, :]
    n2x, n2y = nx[:, None] + d * np.cos(h2), ny[:, None] + d * np.sin(h2)
    second = hard(lim, keepouts, nx[:, None], ny[:, None], n2x, n2y, h2)
    slack2 = np.full(second.shape, np.inf)
    # An escape circle (a clear max-turn circle) that also keeps d_min from where the
    # neighbour will be next: a pose that has one need not fly into a corner it shares.
    rho = lim.turn_radius_m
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
    return Safety(ok, room, m1, two, np.minimum(m1, m4), escape, opening, roomy)


def _room(lim: Limits, keepouts, nx, ny) -> np.ndarray:
    """Signed clearance (m) of the points from the area's edge and every known keep-out."""
    w, h = lim.width_m, lim.height_m
    room = np.minimum(np.minimum(nx, w - nx), np.minimum(ny, h - ny))
    for t in keepouts:
        room = np.minimum(room, np.hypot(nx - t.x_m, ny - t.y_m) - t.radius_m)
    return room


def choose(ev: Safety, by) -> int:
    """The index ``by(mask)`` gives in the strictest tier of candidates that has any.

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
            return by(mask)
    for mask, room in ((two & ev.escape & ev.opening, ev.m4), (two & ev.escape, ev.m4), (two, ev.m4),
                       (safe, ev.two), (ev.ok, ev.m1)):
        if mask.any():
            idx = np.flatnonzero(mask)
            return int(idx[np.argmax(room[idx])])
    # No safe step at all: the invariant cannot break where UAVs fly their steps exactly
    # (the kinematic simulator), but an aircraft's tracking error can carry it over the
    # area's edge or into a keep-out's margin. Head back in, the fastest way there is.
    return int(np.argmax(ev.room))


def pick(ev: Safety, preference: np.ndarray) -> int:
    """Best candidate by ``preference`` (higher first) in the safest tier that has one."""

    def best(mask):
        idx = np.flatnonzero(mask)
        return int(idx[np.argmax(preference[idx])])

    return choose(ev, best)


def toward(lim: Limits, keepouts, obs: Observation, desired_deg: float, neighbours) -> float:
    """The safe heading closest to ``desired_deg`` (clamped to the turn limit first) for the
    step from ``obs``'s pose."""
    want = clamp_turn(obs.heading_deg, desired_deg, lim.turn_deg)
    heads = np.concatenate([[want], obs.heading_deg + lim.offsets_deg])
    ev = evaluate(lim, keepouts, obs.x_m, obs.y_m, heads, neighbours)
    pref = -np.abs((heads - want + 180.0) % 360.0 - 180.0)
    return float(heads[pick(ev, pref)])
