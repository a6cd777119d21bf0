"""The scenario flown by real aircraft: steps in seconds, and the mission clock.

A scenario is in metres and cells, and one step is one flight displacement d (the paper's
10 cells). An aircraft that cruises at V covers d in ``d / V`` seconds, so that is how long a
step lasts when the scenario is flown; targets keep moving one cell per step (as in the
paper), so their speed scales with the step. :func:`flown_at` gives that scenario; the
planner, the world and the metrics then all work in the same steps and metres.

:class:`MissionClock` maps steps to mission time: step k starts at ``t0_s + k * step_s``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .scenario import Scenario, ScenarioError

__all__ = ["flown_at", "turn_per_step_deg", "MissionClock", "uav_spans"]


def flown_at(sc: Scenario, airspeed_mps: float, max_turn_deg: float | None = None,
             track_margin_m: float | None = None) -> Scenario:
    """``sc`` with its UAVs at ``airspeed_mps``: a step lasts d / V and targets still move
    V_T * step_s of the original scenario per step. d, R_S and every distance stay.

    ``max_turn_deg``: the turn per step the aircraft can really fly (at most the scenario's
    phi_max), which the planner then plans with; ``track_margin_m``: the room the planner
    leaves for the aircraft's tracking error (see :class:`~disomp_mav.scenario.UavModel`)."""
    if not (math.isfinite(airspeed_mps) and airspeed_mps > 0):
        raise ScenarioError(f"airspeed: must be a positive number of m/s, got {airspeed_mps!r}")
    m = sc.uav_model
    d = m.step_m
    step_s = d / airspeed_mps
    target_per_step_m = sc.target_model.speed_mps * m.step_s
    turn = m.max_turn_deg if max_turn_deg is None else min(m.max_turn_deg, max_turn_deg)
    margin = m.track_margin_m if track_margin_m is None else track_margin_m
    return dataclasses.replace(
        sc,
        uav_model=dataclasses.replace(m, speed_mps=airspeed_mps, step_s=step_s, max_turn_deg=turn, track_margin_m=margin),
        target_model=dataclasses.replace(sc.target_model, speed_mps=target_per_step_m / step_s),
    )


def uav_spans(sc: Scenario, steps: int) -> dict[int, tuple[int, int]]:
    """Each UAV's life in a mission of ``steps``: (its join step, the step at whose start it is
    last seen: the step it is lost at, or ``steps``), for the UAVs that join before the end."""
    out = {}
    for u in sc.uav:
        if u.join_step >= steps:
            continue
        lost = sc.lost_step(u.id)
        out[u.id] = (u.join_step, steps if lost is None or lost > steps else lost)
    return out


def turn_per_step_deg(step_m: float, airspeed_mps: float, bank_deg: float, g_mps2: float = 9.80665) -> float:
    """The heading change over a step of ``step_m`` (measured between chords, as the planner
    counts it) of an aircraft turning at ``bank_deg`` in a coordinated level turn."""
    radius = airspeed_mps**2 / (g_mps2 * math.tan(math.radians(bank_deg)))
    return math.degrees(2.0 * math.asin(min(1.0, step_m / (2.0 * radius))))


@dataclass(frozen=True)
class MissionClock:
    """Step k starts at mission time ``t0_s + k * step_s`` (seconds)."""

    step_s: float
    t0_s: float = 0.0

    def time_of(self, step: float) -> float:
        return self.t0_s + step * self.step_s

    def step_at(self, t_s: float) -> float:
        """The (fractional) step at mission time ``t_s``; negative before step 0."""
        return (t_s - self.t0_s) / self.step_s
