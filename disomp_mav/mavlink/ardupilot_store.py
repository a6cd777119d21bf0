"""What ArduPilot keeps of a mission item, and so gives back on download, sans-IO.

ArduPilot does not store MISSION_ITEM_INT as it arrives: ``AP_Mission::mavlink_int_to_mission_cmd``
packs it into a 15-byte command (a location, or a few integer fields) and
``mission_cmd_to_mavlink_int`` unpacks it on download. :func:`ardupilot_stored` is that round trip
(read from ArduPilot's source, ``libraries/AP_Mission/AP_Mission.cpp``, the fence and rally item
protocols, and checked against ArduPlane 4.8 SITL by the tests), as Plane builds it:

- A command with a location (:data:`LOCATION_COMMANDS`) keeps x and y exactly and z in whole
  centimetres (float32 ``z * 100`` truncated, back as ``cm * 0.01f``); its frame comes back as
  GLOBAL (0) for 0, 2 and 5, GLOBAL_RELATIVE_ALT (3) for 3 and 6, GLOBAL_TERRAIN_ALT (10) for 10
  and 11. Any other command comes back in frame 0 with x, y, z 0, except the few that keep
  fields there (a camera's shooting command in x, a gimbal's id in z).
- Plane takes the 64 commands of :data:`PLANE_MISSION_COMMANDS` in a mission and refuses any
  other with MAV_MISSION_UNSUPPORTED (a copter's spline waypoint, a camera mode, DO_SET_MODE).
- Parameters are packed per command (:data:`_PARAMS`): kept as float32, truncated into an
  integer field (uint8 ... int16, wrapping out of range), kept in hundredths, reduced to a sign
  or a flag, or dropped (0). A NaN is refused (MAV_MISSION_INVALID_PARAMn) except where
  :data:`NAN_ALLOWED` says; the NaN that ArduPilot allows in a waypoint's, landing's or
  take-off's param4 comes back 0 (a landing's param4 is a direction: +1). Plane keeps a NAV_WAYPOINT's acceptance and pass radii (param2,
  param3) as whole metres 0-255 and drops param1 (the hold time) and param4 (the yaw).
- autocontinue comes back 1 and current 0.
- Fence items (5000-5004) come back in frame 0 with z 0; a polygon vertex keeps its vertex count
  (param1, uint8), a circle its radius (whole metres when within 0.001 of one).
- Rally points keep lat/lon exactly and z as whole metres (int16), in frame 0 (AMSL), 3
  (relative) or 10 (terrain) as sent (the _INT twins as their float frames).

A command the table does not model is compared as float32 with x, y, z as sent.
"""

from __future__ import annotations

import math
import struct
from dataclasses import replace

from .mission import FENCE, RALLY, MissionItem

__all__ = ["ardupilot_stored", "LOCATION_COMMANDS", "PLANE_MISSION_COMMANDS", "NAN_ALLOWED", "nan_refused",
           "stored_frame"]

# AP_Mission::stored_in_location: the commands ArduPilot keeps a location for
LOCATION_COMMANDS = frozenset((16, 17, 18, 19, 21, 22, 30, 31, 36, 82, 84, 85, 92, 94, 179, 188, 189, 191, 195, 201))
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


def _hundredths(v):
    """A value kept as a uint16 of hundredths and given back times 0.01f (a payload place's
    descent, an engine start's height delay)."""
    if not math.isfinite(v):
        return 0.0
    return _f32(_u16(_f32(_f32(v) * _f32(100.0))) * _f32(0.01))


def _bit0(v):
    return float(int(math.trunc(v)) & 1) if math.isfinite(v) else 0.0


def _half(v):
    """A float16 field (what a script's NAV_SCRIPT_TIME-like arguments are kept in)."""
    try:
        return struct.unpack("<e", struct.pack("<e", v))[0]
    except OverflowError:
        return math.copysign(math.inf, v)


def _two(v):
    return 2.0  # DO_MOUNT_CONTROL: the mount mode is not kept; MAVLink targeting comes back


_Z = (_zero, _zero, _zero)  # x, y, z of a command without a location

# command -> how (param1, param2, param3, param4) and, for a command without a location,
# (x, y, z) come back: Plane's whole mission command set, measured on ArduPlane 4.8 SITL by
# sending each command twice with values that tell the field types apart
# (``tests/fixtures/ardupilot_commands.json``; AP_Mission's source says the same of the
# commonest ones). A mission item of any other command is refused: MAV_MISSION_UNSUPPORTED.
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
    36: (_u16, _zero, _zero, _zero),                            # NAV_ARC_WAYPOINT
    83: (_keep, _keep, _u8, _zero),                             # NAV_ALTITUDE_WAIT
    84: (_zero, _zero, _zero, _zero),                           # NAV_VTOL_TAKEOFF
    85: (_u16, _zero, _zero, _zero),                            # NAV_VTOL_LAND
    92: (_u16, _zero, _zero, _zero),                            # NAV_GUIDED_ENABLE
    93: (_keep, _i8, _i8, _i8),                                 # NAV_DELAY
    94: (_hundredths, _zero, _zero, _zero),                     # NAV_PAYLOAD_PLACE: max descent
    112: (_keep, _zero, _zero, _zero),                          # CONDITION_DELAY
    114: (_keep, _zero, _zero, _zero),                          # CONDITION_DISTANCE
    115: (_keep, _keep, _i8, _u8),                              # CONDITION_YAW
    177: (_u16, _i16, _zero, _zero),                            # DO_JUMP: target, repeats
    178: (_u8, _keep, _keep, _zero),                            # DO_CHANGE_SPEED: kind, speed, throttle
    179: (_u16, _zero, _zero, _zero),                           # DO_SET_HOME
    181: (_u8, _u8, _zero, _zero),                              # DO_SET_RELAY
    182: (_u8, _i16, _keep, _zero),                             # DO_REPEAT_RELAY
    183: (_u8, _u16, _zero, _zero),                             # DO_SET_SERVO
    184: (_u8, _u16, _i16, _keep),                              # DO_REPEAT_SERVO
    188: (_zero, _zero, _zero, _zero),                          # DO_RETURN_PATH_START
    189: (_zero, _zero, _zero, _zero),                          # DO_LAND_START
    191: (_zero, _zero, _zero, _zero),                          # DO_GO_AROUND
    193: (_u16, _zero, _zero, _zero),                           # DO_PAUSE_CONTINUE
    194: (_u16, _zero, _zero, _zero),                           # DO_SET_REVERSE
    195: (_u16, _zero, _zero, _zero),                           # DO_SET_ROI_LOCATION
    197: (_u16, _zero, _zero, _zero),                           # DO_SET_ROI_NONE
    201: (_u16, _zero, _zero, _zero),                           # DO_SET_ROI
    202: (_u8, _u16, _u8, _u16, _u8, _u8, _keep),              # DO_DIGICAM_CONFIGURE (x, y, z kept too)
    203: (_u8, _u8, _i8, _u8, _u8, _u8, _zero),                # DO_DIGICAM_CONTROL (x: shooting, y: command id)
    205: (_keep, _keep, _keep, _zero, _zero, _zero, _two),      # DO_MOUNT_CONTROL
    206: (_keep, _zero, _u8, _zero),                            # DO_SET_CAM_TRIGG_DIST
    207: (_u16, _zero, _zero, _zero),                           # DO_FENCE_ENABLE
    208: (_u16, _zero, _zero, _zero),                           # DO_PARACHUTE
    210: (_u16, _zero, _zero, _zero),                           # DO_INVERTED_FLIGHT
    211: (_u8, _u8, _zero, _zero),                              # DO_GRIPPER
    212: (_u16, _zero, _zero, _zero),                           # DO_AUTOTUNE_ENABLE
    213: (_keep, _keep, _u8, _zero),                            # DO_SET_ROI_SYSID-like (Plane's 213)
    215: (_u16, _zero, _zero, _zero),                           # DO_SET_RESUME_REPEAT_DIST
    216: (_u16, _zero, _zero, _zero),                           # DO_SPRAYER
    217: (_u16, _keep, _keep, _keep),                           # DO_SEND_SCRIPT_MESSAGE
    218: (_u16, _u8, _zero, _zero),                             # DO_AUX_FUNCTION
    222: (_u16, _keep, _keep, _keep),                           # DO_GUIDED_LIMITS
    223: (_flag, _flag, _hundredths, _bit0),                    # DO_ENGINE_CONTROL
    531: (_u8, _keep, _zero, _zero),                            # SET_CAMERA_ZOOM
    532: (_u8, _keep, _zero, _zero),                            # SET_CAMERA_FOCUS
    534: (_u8, _u8, _u8, _zero),                               # SET_CAMERA_SOURCE
    600: (_u16, _zero, _zero, _zero),                           # JUMP_TAG
    601: (_u16, _i16, _zero, _zero),                            # DO_JUMP_TAG
    1000: (_i8, _i16, _i8, _i8, _u8, _zero, _u8),              # DO_GIMBAL_MANAGER_PITCHYAW (x: flags, z: gimbal)
    2000: (_u8, _keep, _u16, _u16),                            # IMAGE_START_CAPTURE
    2001: (_u16, _zero, _zero, _zero),                          # IMAGE_STOP_CAPTURE
    2500: (_u8, _zero, _zero, _zero),                           # VIDEO_START_CAPTURE
    2501: (_u8, _zero, _zero, _zero),                           # VIDEO_STOP_CAPTURE
    3000: (_u8, _zero, _zero, _zero),                           # DO_VTOL_TRANSITION
    42600: (_u8, _u8, _keep, _keep),                            # DO_WINCH
    42702: (_u8, _u8, _half, _half, _i16, _i16, _zero),         # a script's command (float16 arguments)
}
# NAV_SCRIPT_TIME (42703) is taken but its fields are range-checked in ways two probes do not
# pin down: it is compared as float32, as any command this table does not model.
PLANE_MISSION_COMMANDS = frozenset(_PARAMS) | {42703}

# MAV_CMD -> which of params 1-4 may be NaN (bit k: param k + 1), as AP_Mission's
# sanity_check_params has it; a NaN anywhere else is refused with MAV_MISSION_INVALID_PARAMn
# (measured: NAV_WAYPOINT's param1, DO_CHANGE_SPEED's param3).
NAN_ALLOWED = {16: 1 << 3, 21: 1 << 3, 22: 1 << 3, 84: 1 << 3, 85: (1 << 2) | (1 << 3)}


def nan_refused(command: int, params) -> int | None:
    """The first of params 1-4 (1-based) that ArduPilot refuses as NaN or infinite, or None."""
    allowed = NAN_ALLOWED.get(command, 0)
    for k, p in enumerate(params):
        if math.isinf(p) or (math.isnan(p) and not allowed & (1 << k)):
            return k + 1
    return None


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
    elif how is not None:
        fx, fy, fz = how[4:] or _Z
        x, y, z = int(fx(float(item.x))), int(fy(float(item.y))), fz(item.z)
    else:
        x, y, z = item.x, item.y, _keep(item.z)
    return replace(item, frame=stored_frame(item), current=0, autocontinue=1, param1=params[0], param2=params[1],
                   param3=params[2], param4=params[3], x=x, y=y, z=z)

