"""What ArduPilot keeps of a mission item, and so gives back on download, sans-IO.

ArduPilot does not store MISSION_ITEM_INT as it arrives: ``AP_Mission::mavlink_int_to_mission_cmd``
packs it into a 15-byte command (a location, or a few integer fields) and
``mission_cmd_to_mavlink_int`` unpacks it on download. :func:`ardupilot_stored` is that round trip
(read from ArduPilot's source, ``libraries/AP_Mission/AP_Mission.cpp``, the fence and rally item
protocols, and checked against ArduPlane 4.8 SITL by the tests), as Plane builds it:

- A command with a location (:data:`LOCATION_COMMANDS`) keeps x and y exactly and z in whole
  centimetres (float32 ``z * 100`` truncated, back as ``cm * 0.01f``); its frame comes back as
  GLOBAL (0) for 0, 2 and 5, GLOBAL_RELATIVE_ALT (3) for 3 and 6, GLOBAL_TERRAIN_ALT (10) for 10
  and 11. Any other command comes back in frame 0 with x, y, z 0.
- Parameters are packed per command (:data:`_PARAMS`): kept as float32, truncated into an
  integer field (uint8 ... int16), reduced to a sign or a flag, or dropped (0). The NaN that
  ArduPilot allows in a waypoint's, landing's or take-off's param4 comes back 0 (a landing's
  param4 is a direction: +1). Plane keeps a NAV_WAYPOINT's acceptance and pass radii (param2,
  param3) as whole metres 0-255 and drops param1 (the hold time) and param4 (the yaw).
- autocontinue comes back 1 and current 0.
- Fence items (5000-5004) come back in frame 0 with z 0; a polygon vertex keeps its vertex count
  (param1, uint8), a circle its radius (whole metres when within 0.001 of one).
- Rally points keep lat/lon exactly and z as whole metres (int16), in frame 0 (AMSL), 3
  (relative) or 10 (terrain) as sent (the _INT twins as their float frames).

Commands it does not know are kept as float32, which is what the comparison then expects.
"""

from __future__ import annotations

import math
import struct
from dataclasses import replace

from .mission import FENCE, RALLY, MissionItem

__all__ = ["ardupilot_stored", "LOCATION_COMMANDS", "stored_frame"]

# AP_Mission::stored_in_location: the commands ArduPilot keeps a location for
LOCATION_COMMANDS = frozenset((16, 17, 18, 19, 21, 22, 30, 31, 82, 84, 85, 94, 179, 189, 201))
_FRAME = {0: 0, 2: 0, 5: 0, 3: 3, 6: 3, 10: 10, 11: 10}


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _trunc(v: float, lo: int, hi: int) -> float:
    """A float assigned to an integer field: truncated toward zero, NaN as 0; out of the
    field's range it wraps as the x86 conversion does (what ArduPlane SITL gives back)."""
    if not math.isfinite(v):
        return 0.0
    n = math.trunc(v)
    span = hi - lo + 1
    return float((n - lo) % span + lo)


def _u8(v):
    return _trunc(v, 0, 255)


def _u16(v):
    return _trunc(v, 0, 65535)


def _i16(v):
    return _trunc(v, -32768, 32767)


def _i8(v):
    return _trunc(v, -128, 127)


def _keep(v):
    return _f32(v) if math.isfinite(v) else 0.0


def _zero(v):
    return 0.0


def _sign(v):
    return -1.0 if v < 0 else 1.0


def _flag(v):
    return 1.0 if v > 0 else 0.0


def _signed_u16(v):
    """A magnitude in a uint16 with the sign as a flag (loiter radius and direction)."""
    if not math.isfinite(v):
        return 0.0
    m = _u16(abs(v))
    return -m if v < 0 else m


def _loiter_turns_radius(v):
    if not math.isfinite(v):
        return 0.0
    r = abs(v)
    m = float(math.trunc(r)) if r <= 255 else min(255.0, float(math.trunc(r * 0.1))) * 10.0
    return -m if v < 0 else m


def _wp_radius(v):
    """Plane's NAV_WAYPOINT radii: a uint16 capped at 255 into one byte each (a negative one
    wraps to 65535 first, so comes back 255)."""
    if not math.isfinite(v):
        return 0.0
    return 255.0 if v < 0 else float(min(255, math.trunc(v)))


# command -> how (param1, param2, param3, param4) come back
_PARAMS = {
    16: (_zero, _wp_radius, _wp_radius, _zero),                 # NAV_WAYPOINT (Plane)
    17: (_zero, _zero, _signed_u16, _zero),                     # NAV_LOITER_UNLIM: radius, direction
    18: (lambda v: float(min(255, _u16(v))), _zero, _loiter_turns_radius, _flag),  # NAV_LOITER_TURNS
    19: (_u16, _zero, _sign, _flag),                            # NAV_LOITER_TIME: seconds, direction, exit
    20: (_zero, _zero, _zero, _zero),                           # NAV_RETURN_TO_LAUNCH
    21: (_u16, _zero, _zero, _sign),                            # NAV_LAND: abort altitude, direction
    22: (_u16, _zero, _zero, _zero),                            # NAV_TAKEOFF: pitch
    30: (_u16, _zero, _zero, _zero),                            # NAV_CONTINUE_AND_CHANGE_ALT
    31: (_zero, _signed_u16, _zero, _flag),                     # NAV_LOITER_TO_ALT
    82: (_u16, _zero, _zero, _zero),                            # NAV_SPLINE_WAYPOINT
    84: (_zero, _zero, _zero, _zero),                           # NAV_VTOL_TAKEOFF
    85: (_u16, _zero, _zero, _zero),                            # NAV_VTOL_LAND
    93: (_keep, _i8, _i8, _i8),                                 # NAV_DELAY
    94: (_u16, _zero, _zero, _zero),                            # NAV_PAYLOAD_PLACE: max descent (measured)
    112: (_keep, _zero, _zero, _zero),                          # CONDITION_DELAY
    114: (_keep, _zero, _zero, _zero),                          # CONDITION_DISTANCE
    115: (_keep, _keep, _i8, _u8),                              # CONDITION_YAW
    177: (_u16, _i16, _zero, _zero),                            # DO_JUMP: target, repeats
    178: (_u8, _keep, _keep, _zero),                            # DO_CHANGE_SPEED: kind, speed, throttle
    179: (_u16, _zero, _zero, _zero),                           # DO_SET_HOME
    183: (_u8, _u16, _zero, _zero),                             # DO_SET_SERVO
    189: (_zero, _zero, _zero, _zero),                          # DO_LAND_START
    201: (_u16, _zero, _zero, _zero),                           # DO_SET_ROI
    205: (_keep, _keep, _keep, _zero),                          # DO_MOUNT_CONTROL
    206: (_keep, _zero, _u8, _zero),                            # DO_SET_CAM_TRIGG_DIST
    207: (_u16, _zero, _zero, _zero),                           # DO_FENCE_ENABLE
    208: (_u16, _zero, _zero, _zero),                           # DO_PARACHUTE
    212: (_u16, _zero, _zero, _zero),                           # DO_AUTOTUNE_ENABLE
    3000: (_u8, _zero, _zero, _zero),                           # DO_VTOL_TRANSITION
}


def stored_frame(item: MissionItem) -> int:
    """The frame an item comes back in."""
    if item.mission_type == FENCE:
        return 0
    if item.mission_type == RALLY:
        return _FRAME.get(item.frame, item.frame)
    return _FRAME.get(item.frame, item.frame) if item.command in LOCATION_COMMANDS else 0


def _centimetres(z: float) -> float:
    cm = math.trunc(_f32(_f32(z) * _f32(100.0))) if math.isfinite(z) else 0
    return _f32(_f32(float(cm)) * _f32(0.01))


def ardupilot_stored(item: MissionItem) -> MissionItem:
    """``item`` as ArduPlane gives it back on download (see the module docstring)."""
    p = (item.param1, item.param2, item.param3, item.param4)
    if item.mission_type == FENCE:
        if item.command in (5003, 5004):  # circles: the radius
            r = item.param1
            kept = float(math.trunc(r)) if math.isfinite(r) and r - math.trunc(r) < 0.001 else _keep(r)
        elif item.command in (5001, 5002):  # polygon vertices: their count
            kept = _u8(item.param1)
        else:
            kept = 0.0
        return replace(item, frame=0, current=0, autocontinue=1, param1=kept, param2=0.0, param3=0.0, param4=0.0, z=0.0)
    if item.mission_type == RALLY:
        z = float(math.trunc(item.z)) if math.isfinite(item.z) else 0.0
        return replace(item, frame=stored_frame(item), current=0, autocontinue=1, param1=0.0, param2=0.0, param3=0.0,
                       param4=0.0, z=z)
    how = _PARAMS.get(item.command)
    params = tuple(f(v) for f, v in zip(how, p)) if how is not None else tuple(_keep(v) for v in p)
    if item.command in LOCATION_COMMANDS:
        x, y, z = item.x, item.y, _centimetres(item.z)
    else:
        x, y, z = 0, 0, 0.0
    return replace(item, frame=stored_frame(item), current=0, autocontinue=1, param1=params[0], param2=params[1],
                   param3=params[2], param4=params[3], x=x, y=y, z=z)

