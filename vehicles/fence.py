"""The geofence, as ArduPlane's FENCE_* parameters and fence items define it.

``FENCE_TYPE`` bits: 1 a maximum altitude (FENCE_ALT_MAX above home), 2 a circle of
FENCE_RADIUS around home, 4 the fence uploaded with the mission protocol (mission type
FENCE: inclusion and exclusion polygons, MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION /
_EXCLUSION with the vertex count in param1, and circles, MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION /
_EXCLUSION with the radius in param1), 8 a minimum altitude (FENCE_ALT_MIN). The vehicle is
inside when it is within every inclusion area (when there are any) and outside every
exclusion area. Positions are compared in the vehicle's local frame (metres north/east).
"""

from __future__ import annotations

import math

__all__ = ["fence_breach", "fence_areas", "POLY_IN", "POLY_OUT", "CIRCLE_IN", "CIRCLE_OUT"]

POLY_IN, POLY_OUT, CIRCLE_IN, CIRCLE_OUT = 5001, 5002, 5003, 5004  # MAV_CMD_NAV_FENCE_*


def _inside_polygon(p: tuple[float, float], poly: list[tuple[float, float]]) -> bool:
    x, y = p
    inside = False
    j = len(poly) - 1
    for i in range(len(poly)):
        xi, yi = poly[i]
        xj, yj = poly[j]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


def fence_areas(items, local_of) -> list[tuple[int, object]]:
    """The fence ``items`` (MissionItems of mission type FENCE) as (command, polygon in local
    metres | (centre, radius)) pairs, ``local_of(lat, lon)`` giving local metres. A polygon
    whose vertex count does not match its items is left out."""
    out = []
    k = 0
    while k < len(items):
        it = items[k]
        local = local_of(it.x / 1e7, it.y / 1e7)
        if it.command in (CIRCLE_IN, CIRCLE_OUT):
            out.append((it.command, (local, it.param1)))
            k += 1
        elif it.command in (POLY_IN, POLY_OUT):
            n = int(it.param1)
            group = items[k:k + n]
            if n >= 3 and len(group) == n and all(g.command == it.command for g in group):
                out.append((it.command, [local_of(g.x / 1e7, g.y / 1e7) for g in group]))
                k += n
            else:
                k += 1
        else:
            k += 1
    return out


def fence_breach(p, home_alt_m: float, home_ne: tuple[float, float], items, local_of, s) -> str:
    """What an aircraft at state ``s`` breaches ("" when inside every fence it checks): ``p``
    its FENCE_* parameters, its home's altitude and local position, the fence ``items`` it
    holds and ``local_of`` as in :func:`fence_areas`."""
    kind = int(p["FENCE_TYPE"])
    rel_alt = s.alt_m - home_alt_m
    here = (s.north_m, s.east_m)
    if kind & 1 and rel_alt > p["FENCE_ALT_MAX"]:
        return "max altitude"
    if kind & 8 and rel_alt < p["FENCE_ALT_MIN"]:
        return "min altitude"
    if kind & 2:
        hn, he = home_ne
        if math.hypot(here[0] - hn, here[1] - he) > p["FENCE_RADIUS"]:
            return "circle"
    if kind & 4:
        areas = fence_areas(items, local_of)
        inclusions = [(c, a) for c, a in areas if c in (POLY_IN, CIRCLE_IN)]
        for c, a in areas:
            if c == POLY_OUT and _inside_polygon(here, a):
                return "exclusion polygon"
            if c == CIRCLE_OUT and math.hypot(here[0] - a[0][0], here[1] - a[0][1]) < a[1]:
                return "exclusion circle"
        for c, a in inclusions:
            inside = _inside_polygon(here, a) if c == POLY_IN else math.hypot(here[0] - a[0][0], here[1] - a[0][1]) <= a[1]
            if not inside:
                return "inclusion polygon" if c == POLY_IN else "inclusion circle"
    return ""
