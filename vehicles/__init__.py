"""JSBSim fixed-wing vehicles flown by our own autopilot (issue 3).

So far: the airframes (``airframes/``: ``disomp_uav``, written by this project, and JSBSim's
stock ``c172x``), the flight-model wrapper, the autopilot (L1 guidance, altitude and
airspeed hold, attitude loops, ArduPlane's waypoint acceptance) and the airframe checker.
The MAVLink face, modes and clocks are still to come.
"""

from .autopilot import Autopilot, NavCommand, bank_limit_for_turn, waypoint_reached
from .check import CheckReport, check_airframe
from .fdm import AIRFRAMES, AircraftState, Airframe, Controls, Fdm

__all__ = [
    "AIRFRAMES",
    "Airframe",
    "AircraftState",
    "Autopilot",
    "CheckReport",
    "Controls",
    "Fdm",
    "NavCommand",
    "bank_limit_for_turn",
    "check_airframe",
    "waypoint_reached",
]
