"""What an agent observes at the start of a step and what it decides: the planners' inputs
and outputs, the same in the kinematic simulator and in SITL."""

from __future__ import annotations

from dataclasses import dataclass


from ..paper.comm import Message
from .phases import Phase


__all__ = ["TargetSighting", "ThreatSighting", "Observation", "Decision"]


@dataclass(frozen=True)
class TargetSighting:
    """A target inside the sensor radius: where it is and how it moves."""

    id: int
    x_m: float
    y_m: float
    heading_deg: float
    speed_mps: float
    value: float


@dataclass(frozen=True)
class ThreatSighting:
    """A threat within sensing range: centre and true radius R_T."""

    id: int
    x_m: float
    y_m: float
    radius_m: float


@dataclass(frozen=True)
class Observation:
    """What one UAV has at the start of a step."""

    step: int
    x_m: float
    y_m: float
    heading_deg: float
    targets: tuple[TargetSighting, ...] = ()
    threats: tuple[ThreatSighting, ...] = ()
    messages: tuple[Message, ...] = ()
    destroyed: tuple[int, ...] = ()  # targets this UAV's strikes destroyed (the world says so)


@dataclass(frozen=True)
class Decision:
    heading_deg: float
    x_m: float
    y_m: float
    phase: Phase
    attack_target: int | None
    messages: tuple[Message, ...] = ()
