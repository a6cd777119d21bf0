"""The vehicle's parameters: ArduPlane 4.8's names, types and units, each one acting on the vehicle.

Only parameters that do something here exist; every one is read by the vehicle, the
autopilot or the MAVLink face (docs/arduplane.md). Types are ArduPlane's (AP_Int8 -> INT8,
AP_Int16 -> INT16, AP_Int32 -> INT32, AP_Float -> REAL32), so that MAVSDK's ``get_param_int``
and ``get_param_float`` work on the same parameters as on ArduPlane.

Where a default differs from ArduPlane's (``ardupilot`` below: what ArduPlane 4.8 SITL's
plane model has, measured), this vehicle's airframe or its use needs it, and ``why`` says so.

A value is held as ArduPlane 4.8 holds it (measured): an integer type truncates toward zero
and saturates at its type's range (WP_RADIUS 100000 is held as 32767), a float is held as
given, whatever its range; only a NaN or an infinity is refused. What the vehicle *flies* is
the held value brought into the range it can fly (``lo`` .. ``hi``) and made consistent
(AIRSPEED_MIN <= AIRSPEED_CRUISE <= AIRSPEED_MAX, PTCH_LIM_MIN_DEG < PTCH_LIM_MAX_DEG,
THR_MIN <= THR_MAX, RTL_ALTITUDE -1 or at least 10 m): ``params[name]`` is that value,
``params.held(name)`` what a client reads back.

ArduPlane 4.5 and 4.6 named five of them otherwise (SYSID_THISMAV, SYSID_MYGCS,
SYSID_ENFORCE for MAV_OPTIONS bit 0, SR0_* for MAV1_*, and had no MAV_GCS_SYSID_HI):
:data:`NAMES_45` maps them, for a face that presents the older names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .limits import MIN_TARGET_ALT_REL_M

__all__ = ["ParamSpec", "PARAMS", "PARAM_DEFAULTS", "Params", "INT8", "INT16", "INT32", "REAL32", "STREAMS",
           "NAMES_45", "TYPES_45", "MAV_OPTIONS_ENFORCE"]

INT8, INT16, INT32, REAL32 = 2, 4, 6, 9  # MAV_PARAM_TYPE
_TYPE_RANGE = {INT8: (-128, 127), INT16: (-32768, 32767), INT32: (-(1 << 31), (1 << 31) - 1)}
MAV_OPTIONS_ENFORCE = 1  # MAV_OPTIONS bit 0: only ground stations (MAV_GCS_SYSID..HI) and its own system command


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: int
    default: float
    lo: float        # the range the vehicle flies; a value held beyond it flies as the nearer end
    hi: float
    units: str
    doc: str
    ardupilot: float | None = None  # ArduPlane 4.8 SITL's default (plane model) where ours differs
    why: str = ""


# The MAVn_ stream groups of ArduPlane's first MAVLink link (SERIAL0) that carry messages
# here (RAW_CTRL, PARAMS and ADSB would carry none, and are left out).
STREAMS = ("RAW_SENS", "EXT_STAT", "RC_CHAN", "POSITION", "EXTRA1", "EXTRA2", "EXTRA3")

_SPECS = [
    ParamSpec("MAV_SYSID", INT16, 1, 1, 250, "", "the vehicle's MAVLink system id; takes effect at once (ArduPlane: after a reboot)"),
    ParamSpec("MAV_GCS_SYSID", INT16, 255, 1, 255, "", "the ground station's system id: with MAV_OPTIONS bit 0, one of the systems whose commands are taken"),
    ParamSpec("MAV_GCS_SYSID_HI", INT16, 0, 0, 255, "", "when above MAV_GCS_SYSID, every sysid from MAV_GCS_SYSID to it is a ground station"),
    ParamSpec("MAV_OPTIONS", INT16, 0, 0, 32767, "", "bit 0: take commands only from the ground stations (MAV_GCS_SYSID..MAV_GCS_SYSID_HI) and this vehicle's own system (its planner); 0, as ArduPlane: from anyone"),
    ParamSpec("ROLL_LIMIT_DEG", REAL32, 45, 5, 80, "deg", "bank limit of the roll loop: the turn limit the planner relies on",
              ardupilot=65, why="the airframe's limit when it air-starts; the SITL launcher sets the one the planner's turn limit needs"),
    ParamSpec("RLL2SRV_TCONST", REAL32, 0.35, 0.1, 2.0, "s", "roll loop time constant: the bank error over it is the roll-rate demand",
              ardupilot=0.25, why="the airframe's (set when it air-starts)"),
    ParamSpec("RLL2SRV_RMAX", INT16, 45, 0, 180, "deg/s", "largest roll-rate demand; 0: no limit", ardupilot=90,
              why="the airframe's (set when it air-starts): the bank closes on the limit without passing it"),
    ParamSpec("PTCH_LIM_MAX_DEG", REAL32, 20, 0, 90, "deg", "highest pitch demand of the altitude loop", ardupilot=25,
              why="the altitude loop was tuned on this airframe with 20 deg (its arduplane.parm has the same)"),
    ParamSpec("PTCH_LIM_MIN_DEG", REAL32, -15, -90, 0, "deg", "lowest pitch demand of the altitude loop",
              ardupilot=-20, why="the airframe's steeper descents overspeed; -15 keeps it within AIRSPEED_MAX"),
    ParamSpec("WP_RADIUS", INT16, 60, 1, 32767, "m", "waypoint acceptance radius (reached within it, or on passing the finish line)",
              ardupilot=50, why="50 m is inside this airframe's turn radius at 25 m/s"),
    ParamSpec("WP_MAX_RADIUS", INT16, 0, 0, 32767, "m", "when > 0, passing a waypoint's finish line counts only within this distance of it"),
    ParamSpec("WP_LOITER_RAD", INT16, 80, -32767, 32767, "m", "loiter radius (negative: counter-clockwise) of LOITER, GUIDED and loiter items",
              ardupilot=80, why="set to 1.5 turn radii of the airframe at cruise when it air-starts"),
    ParamSpec("RTL_RADIUS", INT16, 0, -32767, 32767, "m", "loiter radius over home in RTL; 0: WP_LOITER_RAD"),
    ParamSpec("RTL_ALTITUDE", REAL32, 100, -1, 5000, "m", "altitude above home RTL flies at, -1 or at least 10 (the lowest target altitude); -1: the current altitude"),
    ParamSpec("AIRSPEED_CRUISE", REAL32, 25, 5, 100, "m/s", "airspeed flown unless a command sets another",
              ardupilot=22, why="the airframe's cruise speed"),
    ParamSpec("AIRSPEED_MIN", INT16, 16, 5, 100, "m/s", "lowest airspeed a command may set", ardupilot=10,
              why="the airframe's stall margin"),
    ParamSpec("AIRSPEED_MAX", INT16, 32, 5, 100, "m/s", "highest airspeed a command may set", ardupilot=30,
              why="the airframe's structural limit"),
    ParamSpec("MIN_GROUNDSPEED", REAL32, 0, 0, 100, "m/s", "the airspeed demand rises (up to AIRSPEED_MAX) to keep at least this groundspeed; DO_CHANGE_SPEED type 1 sets it"),
    ParamSpec("TRIM_THROTTLE", INT8, 20, 0, 100, "%", "cruise throttle, the airspeed loop's feed-forward; DO_CHANGE_SPEED's throttle sets it",
              ardupilot=50, why="the airframe's (set when it air-starts)"),
    ParamSpec("THR_MAX", INT8, 100, 0, 100, "%", "highest throttle"),
    ParamSpec("THR_MIN", INT8, 0, 0, 100, "%", "lowest throttle (ArduPlane allows negative for reverse thrust; none here)"),
    ParamSpec("NAVL1_PERIOD", REAL32, 15, 1, 60, "s", "L1 guidance period"),
    ParamSpec("NAVL1_DAMPING", REAL32, 0.75, 0.6, 1.0, "", "L1 guidance damping"),
    ParamSpec("FENCE_ENABLE", INT8, 0, 0, 1, "", "1: the fence of FENCE_TYPE is checked every step, and a breach acts as FENCE_ACTION"),
    ParamSpec("FENCE_TYPE", INT8, 7, 0, 15, "", "fences checked (bits): 1 max altitude, 2 circle around home, 4 polygons and circles uploaded as the fence, 8 min altitude",
              ardupilot=4, why="the circle and the altitude fence need no upload; ArduPlane's default checks only the uploaded fence"),
    ParamSpec("FENCE_ACTION", INT8, 1, 0, 1, "", "on a breach: 0 report it, 1 RTL (ArduPlane also has 6 and 7, GUIDED; not flown here)"),
    ParamSpec("FENCE_ALT_MAX", REAL32, 1000, 10, 5000, "m", "max altitude fence, above home", ardupilot=100,
              why="a search altitude of a few hundred metres must fit under it"),
    ParamSpec("FENCE_ALT_MIN", REAL32, 20, -100, 1000, "m", "min altitude fence, above home", ardupilot=-10,
              why="a vehicle that cannot land is only ever below this by falling"),
    ParamSpec("FENCE_RADIUS", REAL32, 30000, 30, 100000, "m", "circle fence radius around home", ardupilot=300,
              why="a 20 km square search area, the paper's, fits inside it from any start in it"),
    ParamSpec("BATT_CAPACITY", INT32, 3300, 1, 1_000_000, "mAh", "the simulated battery's capacity: its remaining charge is reported against it"),
] + [
    ParamSpec(f"MAV1_{s}", INT16, 1, 0, 50, "Hz", f"rate of the {s} stream group on the link (REQUEST_DATA_STREAM sets it)")
    for s in STREAMS
]
# ArduPlane 4.5 / 4.6's names and types where 4.8's differ (MAV_GCS_SYSID_HI had no counterpart)
NAMES_45: dict[str, str | None] = {"MAV_SYSID": "SYSID_THISMAV", "MAV_GCS_SYSID": "SYSID_MYGCS", "MAV_GCS_SYSID_HI": None,
                                   "MAV_OPTIONS": "SYSID_ENFORCE", **{f"MAV1_{s}": f"SR0_{s}" for s in STREAMS}}
TYPES_45 = {"SYSID_ENFORCE": INT8, "MIN_GROUNDSPEED": INT32}
PARAMS: dict[str, ParamSpec] = {p.name: p for p in _SPECS}
# name -> (default, min, max)
PARAM_DEFAULTS: dict[str, tuple[float, float, float]] = {p.name: (p.default, p.lo, p.hi) for p in _SPECS}


class Params:
    """The parameters as held (ArduPlane's storage rules) and as flown (see the module docstring)."""

    def __init__(self, overrides: dict[str, float] | None = None):
        self._held = {k: float(p.default) for k, p in PARAMS.items()}
        for k, v in (overrides or {}).items():
            self._held[k] = self._stored(k, float(v))
        self._flown = self._fly(self._held)
        self.version = 0  # one more with every set, so a reader knows when to read again

    @staticmethod
    def _stored(name: str, value: float) -> float:
        t = PARAMS[name].type
        if t == REAL32:
            return value
        lo, hi = _TYPE_RANGE[t]
        return float(max(lo, min(hi, math.trunc(value))))  # ArduPilot: cast toward zero, saturated

    @staticmethod
    def _fly(held: dict[str, float]) -> dict[str, float]:
        f = {k: min(max(v, PARAMS[k].lo), PARAMS[k].hi) for k, v in held.items()}
        f["AIRSPEED_MAX"] = max(f["AIRSPEED_MAX"], f["AIRSPEED_MIN"])
        f["AIRSPEED_CRUISE"] = min(max(f["AIRSPEED_CRUISE"], f["AIRSPEED_MIN"]), f["AIRSPEED_MAX"])
        if f["PTCH_LIM_MIN_DEG"] >= f["PTCH_LIM_MAX_DEG"]:
            f["PTCH_LIM_MIN_DEG"] = f["PTCH_LIM_MAX_DEG"] - 1.0
        f["THR_MIN"] = min(f["THR_MIN"], f["THR_MAX"])
        rtl = f["RTL_ALTITUDE"]
        f["RTL_ALTITUDE"] = -1.0 if rtl < 0 else max(rtl, MIN_TARGET_ALT_REL_M)  # RTL at 0 m would fly into the ground
        return f

    def __getitem__(self, name: str) -> float:
        """The value flown."""
        return self._flown[name]

    def held(self, name: str) -> float:
        """The value held, as a client reads it back."""
        return self._held[name]

    def flies_as_held(self, name: str) -> bool:
        return self._flown[name] == self._held[name]

    def __contains__(self, name: str) -> bool:
        return name in self._held

    def names(self) -> list[str]:
        return list(self._held)

    def type_of(self, name: str) -> int:
        return PARAMS[name].type

    def set(self, name: str, value: float) -> bool:
        """Hold a new value as ArduPlane would; False (and no change) when unknown or not finite."""
        if name not in PARAMS or not math.isfinite(value):
            return False
        self._held[name] = self._stored(name, value)
        self._flown = self._fly(self._held)
        self.version += 1
        return True
