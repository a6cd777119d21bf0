"""JSBSim fixed-wing vehicles flown by our own autopilot, with an ArduPlane-like MAVLink face.

The airframes (``airframes/``: ``disomp_uav``, written by this project, and JSBSim's stock
``c172x``), the flight-model wrapper, the autopilot (L1 guidance, altitude and airspeed hold,
a rate-limited roll loop that keeps the bank within the roll limit, ArduPlane's waypoint
acceptance), the airframe checker, the vehicle (modes, missions, ArduPlane 4.8's parameters
in ``params``, the geofence in ``fence``), its MAVLink core (``mavlink_face``, with the
mission protocol in ``mission_protocol``, telemetry in ``messages`` and input checks in
``limits``) and its lockstep and realtime drivers. ``docs/arduplane.md`` compares it with
ArduPlane.
"""

from .autopilot import Autopilot, NavCommand, bank_limit_for_turn, waypoint_reached
from .check import MANOEUVRES, CheckReport, check_airframe, fly_manoeuvre
from .fdm import AIRFRAMES, AircraftState, Airframe, Controls, Fdm
from .mavlink_face import VehicleMavlink
from .vehicle import Vehicle

__all__ = [
    "AIRFRAMES",
    "Airframe",
    "AircraftState",
    "Autopilot",
    "CheckReport",
    "Controls",
    "Fdm",
    "MANOEUVRES",
    "NavCommand",
    "Vehicle",
    "VehicleMavlink",
    "bank_limit_for_turn",
    "check_airframe",
    "fly_manoeuvre",
    "waypoint_reached",
]
