"""Attack module: parallel-approach guidance to intercept a moving target (paper Sec. 3.3).

Angles follow Fig. 3 of the paper, measured from the baseline (+x, east),
counter-clockwise, in degrees: q is the azimuth of the line of sight from UAV to target,
sigma_T the target's heading, psi_T = q - sigma_T and psi_u = q - sigma_u. Parallel
approach keeps the line of sight from rotating (Eq. 19):

    V_u sin(psi_u) = V_T sin(psi_T)   =>   psi_u = arcsin(V_T sin(psi_T) / V_u)   (Eq. 20)

and the commanded heading is sigma_u = q - psi_u. When |V_T sin psi_T| > V_u there is no
real solution and the UAV flies pure pursuit (sigma_u = q).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..geometry import wrap_deg

__all__ = ["AttackCommand", "pa_heading", "clamp_turn"]


@dataclass(frozen=True)
class AttackCommand:
    heading_deg: float
    parallel_approach: bool  # False: pure pursuit, PA had no solution


def pa_heading(
    ux_m: float,
    uy_m: float,
    uav_speed_mps: float,
    tx_m: float,
    ty_m: float,
    target_heading_deg: float,
    target_speed_mps: float,
) -> AttackCommand:
    """The heading of Eq. 20 for a UAV at (ux, uy) against a target at (tx, ty)."""
    q = math.atan2(ty_m - uy_m, tx_m - ux_m)
    psi_t = q - math.radians(target_heading_deg)
    s = target_speed_mps * math.sin(psi_t) / uav_speed_mps
    if abs(s) > 1.0:
        return AttackCommand(wrap_deg(math.degrees(q)), False)
    return AttackCommand(wrap_deg(math.degrees(q - math.asin(s))), True)


def clamp_turn(current_deg: float, desired_deg: float, max_turn_deg: float) -> float:
    """``desired_deg`` limited to within ``max_turn_deg`` of ``current_deg``."""
    delta = wrap_deg(desired_deg - current_deg)
    return wrap_deg(current_deg + max(-max_turn_deg, min(max_turn_deg, delta)))
