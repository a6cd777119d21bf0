"""What PX4 keeps of a mission item, and so gives back on download, sans-IO.

PX4's ``mavlink_mission.cpp`` turns each MISSION_ITEM_INT into its own ``mission_item_s``
(``parse_mavlink_mission_item``) and back (``format_mavlink_mission_item``). :func:`px4_stored`
is that round trip as PX4 1.15 does it, measured on its SITL (SIH fixed-wing) by sending every
command of the dialect in each frame with values that tell the fields apart
(``tests/fixtures/px4_commands.json``):

- A command with a position (:data:`POSITION_COMMANDS`) is taken in a global frame only (0, 3
  and their ``_INT`` twins 5, 6; above terrain, 10 and 11, is MAV_MISSION_UNSUPPORTED_FRAME) and
  comes back in the ``_INT`` twin (0 as 5, 3 as 6) with x, y and z as sent. Its parameters are
  PX4's fields: a yaw (param4) wrapped into [0, 360) degrees, a loiter radius kept, an "exit
  from the tangent" or "heading required" reduced to 0/1, a take-off's pitch and a landing's
  abort altitude dropped (0), a landing's param2 as a uint16.
- Any other command (:data:`DO_COMMANDS`) is taken in frame 2 (MISSION) only, its four
  parameters as float32 (DO_JUMP's target and repeat count as uint16) and x, y as the float32
  PX4 keeps them in. DO_SET_ROI_LOCATION's twin 80 comes back as 201.
- Anything else, or a command in the other kind of frame, is refused: MAV_MISSION_UNSUPPORTED
  (MAV_MISSION_ERROR for a fence or rally item in the mission list; a region of interest, 80 or
  201, in a global frame is refused on its parameters).
"""

from __future__ import annotations

import math
import struct
from dataclasses import replace

from .mission import FENCE, RALLY, MissionItem

__all__ = ["px4_stored", "px4_refusal", "POSITION_COMMANDS", "DO_COMMANDS"]

_f32 = lambda v: struct.unpack("<f", struct.pack("<f", v))[0]  # noqa: E731


def _keep(v):
    return _f32(v)


def _zero(v):
    return 0.0


def _flag(v):
    return 1.0 if v > 0 else 0.0


def _yaw(v):
    return _f32(math.fmod(math.fmod(v, 360.0) + 360.0, 360.0)) if math.isfinite(v) else v


def _u16(v):
    return float(math.trunc(v) % 65536) if math.isfinite(v) else 0.0


# command -> how (param1, param2, param3, param4) come back
_POSITION = {
    16: (_keep, _keep, _zero, _yaw),      # NAV_WAYPOINT: hold time, acceptance radius, yaw
    17: (_zero, _zero, _keep, _yaw),      # NAV_LOITER_UNLIM: radius
    19: (_keep, _flag, _keep, _flag),     # NAV_LOITER_TIME: time, heading required, radius, exit from tangent
    21: (_zero, _u16, _zero, _yaw),       # NAV_LAND: precision-land mode
    22: (_zero, _zero, _zero, _yaw),      # NAV_TAKEOFF
    31: (_flag, _keep, _zero, _flag),     # NAV_LOITER_TO_ALT: heading required, radius, exit from tangent
    84: (_zero, _zero, _zero, _yaw),      # NAV_VTOL_TAKEOFF
    85: (_zero, _zero, _zero, _yaw),      # NAV_VTOL_LAND
    195: (_zero, _zero, _zero, _zero),    # DO_SET_ROI_LOCATION
    4501: (_zero, _zero, _zero, _zero),   # CONDITION_GATE
    5000: (_zero, _zero, _zero, _zero),   # NAV_FENCE_RETURN_POINT
}
POSITION_COMMANDS = frozenset(_POSITION)
DO_COMMANDS = frozenset((20, 80, 93, 112, 114, 177, 178, 179, 187, 189, 196, 197, 200, 201, 203, 204, 205, 206, 211,
                         214, 260, 530, 532, 1000, 1001, 2000, 2001, 2003, 2500, 2501, 3000, 42600))
_GLOBAL = {0: 5, 3: 6, 5: 5, 6: 6}
_GEOFENCE = frozenset((5001, 5002, 5003, 5004, 5100))
_TERRAIN = (10, 11)


def px4_refusal(item: MissionItem) -> str | None:
    """The MAV_MISSION_RESULT name PX4 refuses a mission item with, or None when it takes it."""
    if item.command in POSITION_COMMANDS:
        if item.frame in _TERRAIN:
            return "MAV_MISSION_UNSUPPORTED_FRAME"
        return None if item.frame in _GLOBAL else "MAV_MISSION_UNSUPPORTED"
    if item.frame in _TERRAIN:
        return "MAV_MISSION_UNSUPPORTED_FRAME"
    if item.frame in _GLOBAL and item.command in _GEOFENCE:
        return "MAV_MISSION_ERROR"  # a fence or rally item sent in the mission list
    return None if item.command in DO_COMMANDS and item.frame == 2 else "MAV_MISSION_UNSUPPORTED"


def px4_stored(item: MissionItem) -> MissionItem:
    """``item`` as PX4 gives it back on download (see the module docstring); fence and rally
    items in the ``_INT`` twin of their frame, their values as float32."""
    if item.mission_type in (FENCE, RALLY):
        p = [_f32(v) for v in (item.param1, item.param2, item.param3, item.param4)]
        return replace(item, frame=_GLOBAL.get(item.frame, item.frame), current=0, param1=p[0], param2=p[1],
                       param3=p[2], param4=p[3], z=_f32(item.z))
    how = _POSITION.get(item.command)
    if how is not None:
        p = [f(v) for f, v in zip(how, (item.param1, item.param2, item.param3, item.param4))]
        return replace(item, frame=_GLOBAL.get(item.frame, item.frame), current=0, autocontinue=1, param1=p[0],
                       param2=p[1], param3=p[2], param4=p[3], z=_f32(item.z))
    p = [_f32(v) for v in (item.param1, item.param2, item.param3, item.param4)]
    if item.command == 177:  # DO_JUMP: target and repeat count as uint16
        p[0], p[1] = _u16(item.param1), _u16(item.param2)
    return replace(item, command=201 if item.command == 80 else item.command, current=0, autocontinue=1,
                   param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=int(_f32(float(item.x))),
                   y=int(_f32(float(item.y))), z=_f32(item.z))
