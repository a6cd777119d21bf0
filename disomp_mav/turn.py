"""The turn limit as a fixed-wing flies it: the one place every command takes the roll limit from.

The scenario limits each step of ``d`` metres to a heading change of ``phi_max``: the circle
whose chords of length ``d`` turn by exactly ``phi_max`` has radius ``R = d / (2 sin(phi_max/2))``
(:attr:`disomp_mav.scenario.UavModel.turn_radius_m`). A coordinated level turn of radius ``R``
at airspeed ``V`` banks ``atan(V^2 / (g R))``. The roll limit an autopilot is given
(ArduPlane's ROLL_LIMIT_DEG, PX4's FW_R_LIM, our vehicle's) is that bank less
``ROLL_MARGIN`` of it, room for the closed loop's overshoot, so that the aircraft stays within
the turn the planner planned: 12.3 deg at 25 m/s on ``paper`` (13.7 deg of bank), 9.6 at 22 m/s.
"""

from __future__ import annotations

import math

__all__ = ["G_MPS2", "ROLL_MARGIN", "chord_turn_radius_m", "bank_for_radius_deg", "bank_limit_for_turn",
           "roll_limit_line"]

G_MPS2 = 9.80665
ROLL_MARGIN = 0.1   # share of the turn's bank kept back for the roll loop's overshoot


def chord_turn_radius_m(step_m: float, max_turn_deg: float) -> float:
    """Radius of the circle whose chords of ``step_m`` turn by exactly ``max_turn_deg``."""
    return step_m / (2.0 * math.sin(math.radians(max_turn_deg) / 2.0))


def bank_for_radius_deg(airspeed_mps: float, radius_m: float) -> float:
    """Bank (deg) of a coordinated level turn of ``radius_m`` at ``airspeed_mps``."""
    return math.degrees(math.atan(airspeed_mps**2 / (G_MPS2 * radius_m)))


def bank_limit_for_turn(step_m: float, max_turn_deg: float, airspeed_mps: float,
                        margin_ratio: float = ROLL_MARGIN) -> float:
    """The roll limit (deg) that keeps a coordinated turn within ``max_turn_deg`` per
    ``step_m`` at ``airspeed_mps``: the turn's bank less ``margin_ratio`` of it."""
    return (1.0 - margin_ratio) * bank_for_radius_deg(airspeed_mps, chord_turn_radius_m(step_m, max_turn_deg))


def roll_limit_line(step_m: float, max_turn_deg: float, airspeed_mps: float, param: str = "ROLL_LIMIT_DEG") -> str:
    """The roll limit as every command says it, e.g. "ROLL_LIMIT_DEG 12.3 at 25 m/s (the turn
    limit, 45 deg per 200 m step, is a 261 m radius: 13.7 deg of bank, less 10%)"."""
    radius = chord_turn_radius_m(step_m, max_turn_deg)
    bank = bank_for_radius_deg(airspeed_mps, radius)
    return (f"{param} {bank_limit_for_turn(step_m, max_turn_deg, airspeed_mps):.1f} at {airspeed_mps:g} m/s (the turn "
            f"limit, {max_turn_deg:g} deg per {step_m:g} m step, is a {radius:.0f} m radius: {bank:.1f} deg of bank, "
            f"less {100 * ROLL_MARGIN:g}%)")
