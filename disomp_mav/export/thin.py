"""Thinning a flown path to the few waypoints an autopilot needs.

A path of hundreds of planner steps becomes a mission of far fewer waypoints that (1) stays
within ``tolerance_m`` of every point of the path: each dropped point lies within the
tolerance of the leg that replaces it (Ramer-Douglas-Peucker), and (2) asks for no corner
sharper than the aircraft can fly: a fly-by turn of ``turn_radius_m`` through a corner of
angle theta begins ``R tan(theta / 2)`` before the waypoint and ends as far after it, and
must fit in each leg that meets there.

Where a corner of the thinned path breaks (2), path points around it are kept again and the
legs thinned anew, until every corner fits. A path flown under a turn limit of phi per step
of length d, with the radius of that limit, ``R = d / (2 sin(phi / 2))``, meets (2) at every
one of its own points (for phi up to 120 degrees), so the repair ends, at the latest with
the whole path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Thinned", "thin_path", "corner_fits", "cross_track_m"]


@dataclass(frozen=True)
class Thinned:
    """The kept indices into the path, and what the thinning measured."""

    keep: list[int]
    max_cross_track_m: float   # the farthest any path point lies from its leg
    corners_fit: bool          # every corner within the turn limit (False only for a path that breaks it itself)


def _segment_distances(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of each row of ``p`` from the segment a-b."""
    ab = b - a
    n2 = float(ab @ ab)
    if n2 == 0.0:
        return np.hypot(*(p - a).T)
    t = np.clip(((p - a) @ ab) / n2, 0.0, 1.0)
    q = a + t[:, None] * ab
    return np.hypot(*(p - q).T)


def cross_track_m(points: np.ndarray, keep: list[int]) -> float:
    """The farthest any point of the path lies from the leg of ``keep`` that replaces it."""
    worst = 0.0
    for i, j in zip(keep, keep[1:]):
        if j - i > 1:
            worst = max(worst, float(_segment_distances(points[i + 1:j], points[i], points[j]).max()))
    return worst


def corner_fits(a, v, b, turn_radius_m: float) -> bool:
    """Whether a fly-by turn of ``turn_radius_m`` at corner ``v`` (legs a-v and v-b) fits in
    both legs: ``R tan(theta / 2) <= min(|av|, |vb|)``."""
    ux, uy = v[0] - a[0], v[1] - a[1]
    wx, wy = b[0] - v[0], b[1] - v[1]
    lu, lw = math.hypot(ux, uy), math.hypot(wx, wy)
    if lu == 0.0 or lw == 0.0:
        return False
    cos_t = max(-1.0, min(1.0, (ux * wx + uy * wy) / (lu * lw)))
    theta = math.acos(cos_t)
    if theta >= math.pi - 1e-9:
        return False
    return turn_radius_m * math.tan(theta / 2.0) <= min(lu, lw) * (1.0 + 1e-9)


def _rdp(points: np.ndarray, lo: int, hi: int, tol: float) -> list[int]:
    """Ramer-Douglas-Peucker on points[lo..hi]: the kept indices, lo and hi included."""
    keep = {lo, hi}
    stack = [(lo, hi)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        d = _segment_distances(points[i + 1:j], points[i], points[j])
        k = int(np.argmax(d))
        if d[k] > tol:
            m = i + 1 + k
            keep.add(m)
            stack += [(i, m), (m, j)]
    return sorted(keep)


def _drop_repeats(points: np.ndarray) -> list[int]:
    """Indices of the points that differ from the one before (a waypoint twice is no leg)."""
    out = [0]
    for i in range(1, len(points)):
        if float(np.hypot(*(points[i] - points[out[-1]]))) > 1e-6:
            out.append(i)
    return out


def thin_path(points, tolerance_m: float, turn_radius_m: float) -> Thinned:
    """The waypoints of ``points`` (an (n, 2) array of local metres) to keep; see the module
    docstring. The first and the last point are always kept."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise ValueError("a path is an (n, 2) array of finite metres")
    if not (math.isfinite(tolerance_m) and tolerance_m >= 0 and math.isfinite(turn_radius_m) and turn_radius_m >= 0):
        raise ValueError("the tolerance and the turn radius are finite and >= 0")
    if len(pts) == 0:
        return Thinned([], 0.0, True)
    base = _drop_repeats(pts)
    sub = pts[base]
    n = len(sub)
    forced = {0, n - 1}

    def thin() -> list[int]:
        bounds = sorted(forced)
        keep = [0]
        for lo, hi in zip(bounds, bounds[1:]):
            keep += _rdp(sub, lo, hi, tolerance_m)[1:]
        return keep

    keep = thin()
    while True:
        bad = [k for k in range(1, len(keep) - 1)
               if not corner_fits(sub[keep[k - 1]], sub[keep[k]], sub[keep[k + 1]], turn_radius_m)]
        if not bad:
            break
        grew = False
        for k in bad:  # keep path points again on both sides of each corner that does not fit
            for lo, hi in ((keep[k - 1], keep[k]), (keep[k], keep[k + 1])):
                if hi - lo > 1:
                    forced.add((lo + hi) // 2)
                    grew = True
            forced.add(keep[k])
        if not grew:
            break  # the path's own corners break the limit here: nothing left to add
        keep = thin()
    fits = all(corner_fits(sub[keep[k - 1]], sub[keep[k]], sub[keep[k + 1]], turn_radius_m)
               for k in range(1, len(keep) - 1))
    out = [base[k] for k in keep]
    return Thinned(out, cross_track_m(pts, out), fits)
