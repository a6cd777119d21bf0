"""Local metres <-> WGS84 about a scenario's origin (the area's south-west corner).

A flat-earth (equirectangular) projection about the origin: over a 20 km area its error is
centimetres, and it is the same one the vehicles use about their home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["LocalFrame", "EARTH_RADIUS_M"]

EARTH_RADIUS_M = 6378137.0


@dataclass(frozen=True)
class LocalFrame:
    origin_lat_deg: float
    origin_lon_deg: float

    def to_global(self, x_east_m: float, y_north_m: float) -> tuple[float, float]:
        lat = self.origin_lat_deg + math.degrees(y_north_m / EARTH_RADIUS_M)
        lon = self.origin_lon_deg + math.degrees(x_east_m / (EARTH_RADIUS_M * math.cos(math.radians(self.origin_lat_deg))))
        return lat, lon

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(x_east_m, y_north_m)."""
        y = math.radians(lat_deg - self.origin_lat_deg) * EARTH_RADIUS_M
        x = math.radians(lon_deg - self.origin_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.origin_lat_deg))
        return x, y
