"""Plane geometry in the local frame.

Frame: x east, y north, metres, from the area's south-west corner. Headings are in
degrees (or radians where the name says ``_rad``), counter-clockwise from +x, so
0 deg is east and 90 deg is north, as in the paper's Table 1.
"""

from __future__ import annotations

import math

import numpy as np


def wrap_deg(angle_deg: float) -> float:
    """Wrap an angle to [-180, 180) degrees."""
    return (angle_deg + 180.0) % 360.0 - 180.0



def heading_to(x0_m: float, y0_m: float, x1_m: float, y1_m: float) -> float:
    """Heading in degrees from point 0 to point 1."""
    return math.degrees(math.atan2(y1_m - y0_m, x1_m - x0_m))



def segment_point_distance(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> float:
    """Shortest distance in metres from point P to the segment AB."""
    dx, dy = bx - ax, by - ay
    den = dx * dx + dy * dy
    t = 0.0 if den == 0.0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / den))
    return math.hypot(ax + t * dx - px, ay + t * dy - py)


def segments_distance_min(
    p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray
) -> np.ndarray:
    """Closest approach of two points moving linearly over one step.

    ``p0 -> p1`` and ``q0 -> q1`` are traversed over the same time interval; arrays of
    shape (..., 2). Returns the minimum distance in metres over the interval.
    """
    a = q0 - p0
    b = (q1 - q0) - (p1 - p0)
    bb = np.sum(b * b, axis=-1)
    ab = np.sum(a * b, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(bb > 0.0, np.clip(-ab / np.where(bb > 0.0, bb, 1.0), 0.0, 1.0), 0.0)
    closest = a + t[..., None] * b
    return np.sqrt(np.sum(closest * closest, axis=-1))
