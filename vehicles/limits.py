"""Input checks for what clients ask of the vehicle, ArduPilot's way.

Every number that arrives over MAVLink is checked before it reaches the vehicle: a command
or mission item whose field is NaN, infinite or out of range is refused with the result the
protocol has for it (COMMAND_ACK ``MAV_RESULT_DENIED``, MISSION_ACK
``MAV_MISSION_INVALID_PARAMn``), and the vehicle keeps what it was doing.

- Positions: latitude within +-90 deg and longitude within +-180 deg (ArduPilot's
  ``check_latlng``); 0, 0 means "here" where the command allows it.
- Mission item params 1-4 (AP_Mission's ``sanity_check_params``): never infinite, and NaN
  only where the command gives NaN a meaning (param 4, the yaw, of NAV_WAYPOINT).
- Altitudes (a limit of this vehicle, which has no terrain and no landing): a target must
  be finite and lie between ``MIN_TARGET_ALT_REL_M`` and ``MAX_TARGET_ALT_REL_M`` above
  home. ArduPlane would take -10000 m and fly into the ground; a simulated aircraft that
  cannot land gains nothing from that.
"""

from __future__ import annotations

import math

__all__ = [
    "MIN_TARGET_ALT_REL_M",
    "MAX_TARGET_ALT_REL_M",
    "finite",
    "latlon_ok",
    "alt_rel_ok",
    "as_int",
]

MIN_TARGET_ALT_REL_M = 10.0
MAX_TARGET_ALT_REL_M = 5000.0


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def latlon_ok(lat_deg: float, lon_deg: float) -> bool:
    return finite(lat_deg, lon_deg) and abs(lat_deg) <= 90.0 and abs(lon_deg) <= 180.0


def alt_rel_ok(alt_rel_m: float) -> bool:
    """Whether a target ``alt_rel_m`` above home may be flown to."""
    return math.isfinite(alt_rel_m) and MIN_TARGET_ALT_REL_M <= alt_rel_m <= MAX_TARGET_ALT_REL_M


def as_int(value: float, lo: int, hi: int) -> int | None:
    """``value`` as an int when it is a finite number in [lo, hi], else None: the one place
    a command's float parameter becomes an id, a mode or a flag set."""
    if not math.isfinite(value) or not lo <= value <= hi:
        return None
    return int(value)


