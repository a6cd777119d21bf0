"""A mission item as the MAVLink mission protocol carries it, shared by the ground station's
side (:mod:`.mission_client`) and the vehicle's (``vehicles.mission_protocol``)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["MissionItem", "MISSION", "FENCE", "RALLY"]

MISSION, FENCE, RALLY = 0, 1, 2  # MAV_MISSION_TYPE


@dataclass(frozen=True)
class MissionItem:
    """One item as MISSION_ITEM_INT carries it: x, y in degE7 for global frames."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION
