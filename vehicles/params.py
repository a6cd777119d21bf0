"""The vehicle's parameters: ArduPlane 4.5's names, types and units, each one acting on the vehicle.

Only parameters that do something here exist; every one is read by the vehicle, the
autopilot or the MAVLink face (the "acts on" column of docs/arduplane.md says where). Types
are ArduPlane's (AP_Int8 -> INT8, AP_Int16 -> INT16, AP_Float -> REAL32), so that MAVSDK's
``get_param_int`` and ``get_param_float`` work on the same parameters as on ArduPlane; a
PARAM_SET is rounded to an integer type's value, as ArduPilot stores it.

Where a default differs from ArduPlane's (``ardupilot`` below: what ArduPlane SITL's plane
model has, or ArduPlane 4.5's own default where the model sets none), this vehicle's airframe
or its use needs it, and ``why`` says so.

A set that is unknown, not finite, out of range or inconsistent (AIRSPEED_MIN <=
AIRSPEED_CRUISE <= AIRSPEED_MAX, PTCH_LIM_MIN_DEG < PTCH_LIM_MAX_DEG, THR_MIN <= THR_MAX, RTL_ALTITUDE -1 or
at least 10 m) is refused and the value
held stays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .limits import MIN_TARGET_ALT_REL_M

__all__ = ["ParamSpec", "PARAMS", "PARAM_DEFAULTS", "Params", "INT8", "INT16", "INT32", "REAL32", "STREAMS"]

INT8, INT16, INT32, REAL32 = 2, 4, 6, 9  # MAV_PARAM_TYPE


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: int
    default: float
    lo: float
    hi: float
    units: str
    doc: str
    ardupilot: float | None = None  # ArduPlane's default where ours differs
    why: str = ""


# The SRx_ stream groups of ArduPlane's SERIAL0 link that carry messages here (RAW_CTRL,
# PARAMS and ADSB would carry none, and are left out).
STREAMS = ("RAW_SENS", "EXT_STAT", "RC_CHAN", "POSITION", "EXTRA1", "EXTRA2", "EXTRA3")
_STREAM_DEFAULTS = {"EXT_STAT": 2, "RC_CHAN": 2, "POSITION": 10, "EXTRA1": 10, "EXTRA2": 4, "EXTRA3": 2}
_STREAM_WHY = "the planner flies on 10 Hz position and attitude; ArduPlane's plane model streams 1 Hz until asked"

_SPECS = [
    ParamSpec("SYSID_THISMAV", INT16, 1, 1, 250, "", "the vehicle's MAVLink system id; takes effect at once (ArduPlane: after a reboot)"),
    ParamSpec("SYSID_MYGCS", INT16, 255, 1, 255, "", "the ground station's system id: with SYSID_ENFORCE, the only other system whose commands are taken (ArduPlane 4.8: MAV_GCS_SYSID)"),
    ParamSpec("SYSID_ENFORCE", INT8, 0, 0, 1, "", "1: take commands only from SYSID_MYGCS and this vehicle's own components (its planner, compid 191); 0, as ArduPlane: from anyone (ArduPlane 4.8: MAV_OPTIONS bit 0)"),
    ParamSpec("ROLL_LIMIT_DEG", REAL32, 45, 5, 80, "deg", "bank limit of the roll loop: the turn limit the planner relies on",
              ardupilot=65, why="the airframe's limit when it air-starts; the SITL launcher sets the one the planner's turn limit needs"),
    ParamSpec("RLL2SRV_TCONST", REAL32, 0.35, 0.1, 2.0, "s", "roll loop time constant: the bank error over it is the roll-rate demand",
              ardupilot=0.5, why="the airframe's (set when it air-starts)"),
    ParamSpec("RLL2SRV_RMAX", INT16, 45, 0, 180, "deg/s", "largest roll-rate demand; 0: no limit", ardupilot=0,
              why="the airframe's (set when it air-starts): the bank closes on the limit without passing it"),
    ParamSpec("PTCH_LIM_MAX_DEG", REAL32, 20, 0, 90, "deg", "highest pitch demand of the altitude loop"),
    ParamSpec("PTCH_LIM_MIN_DEG", REAL32, -15, -90, 0, "deg", "lowest pitch demand of the altitude loop",
              ardupilot=-25, why="the airframe's descent at -25 deg overspeeds; -15 keeps it within AIRSPEED_MAX"),
    ParamSpec("WP_RADIUS", INT16, 60, 1, 32767, "m", "waypoint acceptance radius (reached within it, or on passing the finish line)",
              ardupilot=50, why="50 m is inside this airframe's turn radius at 25 m/s"),
    ParamSpec("WP_MAX_RADIUS", INT16, 0, 0, 32767, "m", "when > 0, passing a waypoint's finish line counts only within this distance of it"),
    ParamSpec("WP_LOITER_RAD", INT16, 80, -32767, 32767, "m", "loiter radius (negative: counter-clockwise) of LOITER, GUIDED and loiter items",
              ardupilot=80, why="set to 1.5 turn radii of the airframe at cruise when it air-starts"),
    ParamSpec("RTL_RADIUS", INT16, 0, -32767, 32767, "m", "loiter radius over home in RTL; 0: WP_LOITER_RAD"),
    ParamSpec("RTL_ALTITUDE", REAL32, 100, -1, 5000, "m", "altitude above home RTL flies at, -1 or at least 10 (the lowest target altitude); -1: the current altitude"),
    ParamSpec("AIRSPEED_CRUISE", REAL32, 25, 5, 100, "m/s", "airspeed flown unless a command sets another",
              ardupilot=22, why="the airframe's cruise speed (the plane model's 22 m/s)"),
    ParamSpec("AIRSPEED_MIN", INT16, 16, 5, 100, "m/s", "lowest airspeed a command may set", ardupilot=9,
              why="the airframe's stall margin"),
    ParamSpec("AIRSPEED_MAX", INT16, 32, 5, 100, "m/s", "highest airspeed a command may set", ardupilot=22,
              why="the airframe's structural limit"),
    ParamSpec("MIN_GROUNDSPEED", INT32, 0, 0, 100, "m/s", "the airspeed demand rises (up to AIRSPEED_MAX) to keep at least this groundspeed; DO_CHANGE_SPEED type 1 sets it"),
    ParamSpec("TRIM_THROTTLE", INT8, 20, 0, 100, "%", "cruise throttle, the airspeed loop's feed-forward; DO_CHANGE_SPEED's throttle sets it",
              ardupilot=45, why="the airframe's (set when it air-starts)"),
    ParamSpec("THR_MAX", INT8, 100, 0, 100, "%", "highest throttle"),
    ParamSpec("THR_MIN", INT8, 0, 0, 100, "%", "lowest throttle (ArduPlane allows negative for reverse thrust; none here)"),
    ParamSpec("NAVL1_PERIOD", REAL32, 15, 1, 60, "s", "L1 guidance period", ardupilot=17, why="tuned on this airframe"),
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
] + [
    ParamSpec(f"SR0_{s}", INT16, _STREAM_DEFAULTS.get(s, 1), 0, 50, "Hz", f"rate of the {s} stream group (REQUEST_DATA_STREAM sets it)",
              ardupilot=1, why=_STREAM_WHY if s in _STREAM_DEFAULTS else "")
    for s in STREAMS
]
PARAMS: dict[str, ParamSpec] = {p.name: p for p in _SPECS}
# name -> (default, min, max)
PARAM_DEFAULTS: dict[str, tuple[float, float, float]] = {p.name: (p.default, p.lo, p.hi) for p in _SPECS}


class Params:
    """A self-consistent parameter set held as ArduPilot holds it: integers for integer types."""

    def __init__(self, overrides: dict[str, float] | None = None):
        self._values = {k: float(p.default) for k, p in PARAMS.items()}
        for k, v in (overrides or {}).items():
            self._values[k] = self._stored(k, float(v))

    @staticmethod
    def _stored(name: str, value: float) -> float:
        return float(round(value)) if PARAMS[name].type != REAL32 else value

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __contains__(self, name: str) -> bool:
        return name in self._values

    def names(self) -> list[str]:
        return list(self._values)

    def type_of(self, name: str) -> int:
        return PARAMS[name].type

    def set(self, name: str, value: float) -> bool:
        """Set one parameter; False (and no change) when unknown, out of range or inconsistent."""
        spec = PARAMS.get(name)
        if spec is None or not math.isfinite(value):
            return False
        value = self._stored(name, value)
        if not spec.lo <= value <= spec.hi:
            return False
        trial = {**self._values, name: value}
        if not trial["AIRSPEED_MIN"] <= trial["AIRSPEED_CRUISE"] <= trial["AIRSPEED_MAX"]:
            return False
        if not trial["PTCH_LIM_MIN_DEG"] < trial["PTCH_LIM_MAX_DEG"] or not trial["THR_MIN"] <= trial["THR_MAX"]:
            return False
        if trial["RTL_ALTITUDE"] != -1 and trial["RTL_ALTITUDE"] < MIN_TARGET_ALT_REL_M:
            return False  # RTL at 0 m would fly home into the ground
        self._values = trial
        return True
