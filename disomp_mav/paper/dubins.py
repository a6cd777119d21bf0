"""Dubins paths: the shortest curvature-bounded path between two poses.

A pose is ``(x_m, y_m, heading_rad)`` in the local frame (x east, y north, heading
counter-clockwise from +x). All six words are solved in closed form (Shkel and Lumelsky,
"Classification of the Dubins set", 2001), in the normalised frame where the turning
radius is 1 and the goal lies on the +x axis:

    LSL, RSR, LSR, RSL, RLR, LRL

``L`` turns left (counter-clockwise), ``R`` right, ``S`` goes straight. Public entry
points: :func:`shortest_path` and :func:`all_paths`; :class:`DubinsPath` samples the
result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DubinsPath", "all_paths", "shortest_path", "WORDS"]

_TWO_PI = 2.0 * math.pi

Pose = tuple[float, float, float]


def _mod2pi(a: float) -> float:
    return a - _TWO_PI * math.floor(a / _TWO_PI)


def _lsl(a: float, b: float, d: float):
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    p_sq = 2.0 + d * d - 2.0 * math.cos(a - b) + 2.0 * d * (sa - sb)
    if p_sq < 0.0:
        return None
    tmp = math.atan2(cb - ca, d + sa - sb)
    return _mod2pi(tmp - a), math.sqrt(p_sq), _mod2pi(b - tmp)


def _rsr(a: float, b: float, d: float):
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    p_sq = 2.0 + d * d - 2.0 * math.cos(a - b) + 2.0 * d * (sb - sa)
    if p_sq < 0.0:
        return None
    tmp = math.atan2(ca - cb, d - sa + sb)
    return _mod2pi(a - tmp), math.sqrt(p_sq), _mod2pi(tmp - b)


def _lsr(a: float, b: float, d: float):
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    p_sq = -2.0 + d * d + 2.0 * math.cos(a - b) + 2.0 * d * (sa + sb)
    if p_sq < 0.0:
        return None
    p = math.sqrt(p_sq)
    tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
    return _mod2pi(tmp - a), p, _mod2pi(tmp - b)


def _rsl(a: float, b: float, d: float):
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    p_sq = -2.0 + d * d + 2.0 * math.cos(a - b) - 2.0 * d * (sa + sb)
    if p_sq < 0.0:
        return None
    p = math.sqrt(p_sq)
    tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
    return _mod2pi(a - tmp), p, _mod2pi(b - tmp)


def _rlr(a: float, b: float, d: float):
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    tmp = (6.0 - d * d + 2.0 * math.cos(a - b) + 2.0 * d * (sa - sb)) / 8.0
    if abs(tmp) > 1.0:
        return None
    p = _mod2pi(_TWO_PI - math.acos(tmp))
    t = _mod2pi(a - math.atan2(ca - cb, d - sa + sb) + p / 2.0)
    return t, p, _mod2pi(a - b - t + p)


def _lrl(a: float, b: float, d: float):
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    tmp = (6.0 - d * d + 2.0 * math.cos(a - b) + 2.0 * d * (sb - sa)) / 8.0
    if abs(tmp) > 1.0:
        return None
    p = _mod2pi(_TWO_PI - math.acos(tmp))
    t = _mod2pi(-a - math.atan2(ca - cb, d + sa - sb) + p / 2.0)
    return t, p, _mod2pi(b - a - t + p)


_SOLVERS = {"LSL": _lsl, "RSR": _rsr, "LSR": _lsr, "RSL": _rsl, "RLR": _rlr, "LRL": _lrl}
WORDS = tuple(_SOLVERS)


def _advance(x: float, y: float, h: float, kind: str, length_m: float, radius_m: float) -> Pose:
    """Pose after one segment of ``length_m`` of the given kind."""
    if kind == "S":
        return x + length_m * math.cos(h), y + length_m * math.sin(h), h
    turn = length_m / radius_m
    if kind == "L":
        return (
            x + radius_m * (math.sin(h + turn) - math.sin(h)),
            y - radius_m * (math.cos(h + turn) - math.cos(h)),
            h + turn,
        )
    return (
        x - radius_m * (math.sin(h - turn) - math.sin(h)),
        y + radius_m * (math.cos(h - turn) - math.cos(h)),
        h - turn,
    )


@dataclass(frozen=True)
class DubinsPath:
    """One Dubins path: a start pose, a word and its three segment lengths in metres."""

    start: Pose
    word: str
    lengths_m: tuple[float, float, float]
    radius_m: float

    @property
    def length_m(self) -> float:
        return sum(self.lengths_m)

    def pose_at(self, s_m: float) -> Pose:
        """The pose at arc length ``s_m`` along the path (clamped to [0, length])."""
        x, y, h = self.start
        remaining = min(max(s_m, 0.0), self.length_m)
        for kind, seg in zip(self.word, self.lengths_m):
            run = min(seg, remaining)
            x, y, h = _advance(x, y, h, kind, run, self.radius_m)
            remaining -= run
            if remaining <= 0.0:
                break
        return x, y, _mod2pi(h)

    @property
    def end(self) -> Pose:
        return self.pose_at(self.length_m)

    def sample(self, step_m: float) -> np.ndarray:
        """Poses every ``step_m`` along the path, end included: array (n, 3)."""
        n = max(1, math.ceil(self.length_m / step_m))
        s = np.linspace(0.0, self.length_m, n + 1)
        out = np.empty((n + 1, 3))
        x, y, h = self.start
        seg_start = 0.0
        # Each sample belongs to exactly one segment, the last one taking any rounding.
        which = np.minimum(np.searchsorted(np.cumsum(self.lengths_m), s, side="left"), 2)
        for i, (kind, seg) in enumerate(zip(self.word, self.lengths_m)):
            sel = which == i
            u = np.clip(s[sel] - seg_start, 0.0, seg)
            if kind == "S":
                out[sel] = np.column_stack([x + u * np.cos(h), y + u * np.sin(h), np.full(len(u), h)])
            else:
                side = 1.0 if kind == "L" else -1.0
                turn = side * u / self.radius_m
                out[sel] = np.column_stack([
                    x + side * self.radius_m * (np.sin(h + turn) - math.sin(h)),
                    y - side * self.radius_m * (np.cos(h + turn) - math.cos(h)),
                    h + turn,
                ])
            x, y, h = _advance(x, y, h, kind, seg, self.radius_m)
            seg_start += seg
        out[:, 2] = np.mod(out[:, 2], _TWO_PI)
        return out


def all_paths(start: Pose, goal: Pose, radius_m: float) -> list[DubinsPath]:
    """Every word that has a solution from ``start`` to ``goal``, shortest first."""
    if radius_m <= 0.0:
        raise ValueError(f"turning radius must be positive, got {radius_m}")
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy) / radius_m
    theta = math.atan2(dy, dx) if d > 0.0 else 0.0
    a = _mod2pi(start[2] - theta)
    b = _mod2pi(goal[2] - theta)
    paths = []
    for word, solver in _SOLVERS.items():
        sol = solver(a, b, d)
        if sol is None:
            continue
        lengths = tuple(v * radius_m for v in sol)
        paths.append(DubinsPath(tuple(map(float, start)), word, lengths, radius_m))
    paths.sort(key=lambda p: p.length_m)
    return paths


def shortest_path(start: Pose, goal: Pose, radius_m: float) -> DubinsPath:
    """The shortest Dubins path from ``start`` to ``goal`` with turning radius ``radius_m``."""
    return all_paths(start, goal, radius_m)[0]
