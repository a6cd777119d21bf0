"""Threat-avoidance module: threat judgment and a Dubins-curve path around a threat (Sec. 3.4).

A threat as an agent knows it is a :class:`KeepOut`: its centre and the keep-out radius
lambda * R_T. The safe path of Fig. 5 is built from

1. a Dubins path (:mod:`disomp_mav.paper.dubins`, turning radius from phi_max and d) from the
   UAV's pose to an entry pose on the *orbit*, a circle a little outside the keep-out;
2. an arc of the orbit, turning the way that is shorter, to the exit point where the
   tangent from the orbit runs to the goal;
3. the straight tangent to the goal.

Of the two directions (around the left or the right side) and a few entry points on
each, the shortest path that stays outside every known keep-out and inside the area is
returned as a polyline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .dubins import shortest_path
from ..geometry import segment_point_distance

__all__ = ["KeepOut", "must_avoid", "first_blocking", "avoidance_path"]


@dataclass(frozen=True)
class KeepOut:
    """A threat's keep-out circle: centre in local metres and radius lambda * R_T."""

    id: int
    x_m: float
    y_m: float
    radius_m: float


def must_avoid(x_m: float, y_m: float, reach_m: float, threat: KeepOut) -> bool:
    """Threat judgment: the UAV could enter the keep-out within ``reach_m`` of flight.

    The paper's test is d >= d_il - lambda R_T with d one step; an agent passes as
    ``reach_m`` one step plus the diameter of its turning circle, the distance it needs to
    turn away from a threat it flies straight at.
    """
    return reach_m >= math.hypot(x_m - threat.x_m, y_m - threat.y_m) - threat.radius_m


def first_blocking(
    x_m: float, y_m: float, gx_m: float, gy_m: float, threats: list[KeepOut]
) -> KeepOut | None:
    """The keep-out nearest the UAV that the segment to the goal crosses, or None."""
    hits = [
        (math.hypot(t.x_m - x_m, t.y_m - y_m), t)
        for t in threats
        if segment_point_distance(x_m, y_m, gx_m, gy_m, t.x_m, t.y_m) < t.radius_m
    ]
    return min(hits, key=lambda h: h[0])[1] if hits else None


def _tangent_angle(px: float, py: float, cx: float, cy: float, r: float, side: float) -> float:
    """Angle (from the centre) of the tangent point from P on the circle, for orbit ``side``.

    side = +1 for a counter-clockwise orbit, -1 for clockwise; a point on or inside the
    circle gets its own angle.
    """
    dist = math.hypot(px - cx, py - cy)
    theta = math.atan2(py - cy, px - cx)
    if dist <= r:
        return theta
    return theta + side * math.acos(r / dist)


def _arc(cx: float, cy: float, r: float, a0: float, sweep: float, spacing_m: float) -> np.ndarray:
    n = max(1, math.ceil(abs(sweep) * r / spacing_m))
    a = a0 + np.linspace(0.0, sweep, n + 1)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def _clear(points: np.ndarray, threats: list[KeepOut], width_m: float, height_m: float) -> bool:
    if np.any(points < 0.0) or np.any(points[:, 0] > width_m) or np.any(points[:, 1] > height_m):
        return False
    for t in threats:
        d2 = (points[:, 0] - t.x_m) ** 2 + (points[:, 1] - t.y_m) ** 2
        if np.any(d2 < t.radius_m * t.radius_m):
            return False
    return True


def avoidance_path(
    x_m: float,
    y_m: float,
    heading_deg: float,
    goal_x_m: float,
    goal_y_m: float,
    threat: KeepOut,
    threats: list[KeepOut],
    turn_radius_m: float,
    step_m: float,
    width_m: float,
    height_m: float,
) -> np.ndarray | None:
    """A polyline (n, 2) in local metres from the UAV around ``threat`` to the goal.

    The first point is the UAV's position and the last the goal. None when no path of
    this shape stays clear of every keep-out in ``threats`` and inside the area.
    """
    spacing = step_m / 4.0
    # Chords of length d cut into a circle by its sagitta; the orbit sits outside by more.
    orbit_r = threat.radius_m + max(0.25 * step_m, 2.0 * spacing)
    cx, cy = threat.x_m, threat.y_m
    start = (x_m, y_m, math.radians(heading_deg))
    # Every (side, entry) option with its length in closed form; then the shortest clear one.
    options = []
    for side in (1.0, -1.0):
        exit_a = _tangent_angle(goal_x_m, goal_y_m, cx, cy, orbit_r, -side)
        entry0 = _tangent_angle(x_m, y_m, cx, cy, orbit_r, side)
        for k in range(8):
            entry_a = entry0 + side * math.radians(15.0 * k)
            ex, ey = cx + orbit_r * math.cos(entry_a), cy + orbit_r * math.sin(entry_a)
            dub = shortest_path(start, (ex, ey, entry_a + side * math.pi / 2.0), turn_radius_m)
            sweep = side * ((side * (exit_a - entry_a)) % (2.0 * math.pi))
            xx, xy = cx + orbit_r * math.cos(exit_a), cy + orbit_r * math.sin(exit_a)
            length = dub.length_m + abs(sweep) * orbit_r + math.hypot(goal_x_m - xx, goal_y_m - xy)
            options.append((length, k, side, dub, entry_a, sweep))
    options.sort(key=lambda o: (o[0], o[1], -o[2]))
    others = [t for t in threats if t.id != threat.id]
    for _, _, _, dub, entry_a, sweep in options:
        arc = _arc(cx, cy, orbit_r, entry_a, sweep, spacing)
        head = np.vstack([dub.sample(spacing)[:, :2], arc[1:]])
        # The tail is a tangent of the orbit, outside this threat; other threats and the
        # area are checked on its samples too.
        n_tail = max(1, math.ceil(math.hypot(goal_x_m - arc[-1, 0], goal_y_m - arc[-1, 1]) / spacing))
        tail = np.linspace(arc[-1], (goal_x_m, goal_y_m), n_tail + 1)  # n_tail pieces, none longer than spacing
        if _clear(head, threats, width_m, height_m) and _clear(tail, others, width_m, height_m):
            return np.vstack([head, tail[1:]])
    return None
