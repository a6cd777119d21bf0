"""Flight modes as a table, with ArduPlane's custom-mode numbers.

Rules:
- The vehicle air-starts in LOITER, circling its start point, armed.
- Any mode may be selected from any other, by number (DO_SET_MODE, SET_MODE) or by what a
  command implies: a guided go-to (DO_REPOSITION with the change-mode flag, or a
  MISSION_ITEM_INT with current = 2) selects GUIDED; DO_SET_MISSION_CURRENT does not change
  the mode, as in ArduPlane.
- AUTO needs a mission with at least one item after the home item (seq 0); without one
  the change is refused.
- When AUTO runs out of items it loiters at the last waypoint, staying in AUTO.
- Modes that are not flown here (MANUAL, FBWA, ...) are refused.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Mode", "MODE_NAMES", "can_enter"]


class Mode(IntEnum):
    AUTO = 10
    RTL = 11
    LOITER = 12
    GUIDED = 15


MODE_NAMES = {m: m.name for m in Mode}

# (mode, needs a mission) -> allowed; the table is small because every flown mode may
# follow every other.
_NEEDS_MISSION = {Mode.AUTO: True, Mode.RTL: False, Mode.LOITER: False, Mode.GUIDED: False}


def can_enter(custom_mode: int, has_mission: bool) -> bool:
    """Whether ``custom_mode`` may be entered now."""
    try:
        mode = Mode(custom_mode)
    except ValueError:
        return False
    return has_mission or not _NEEDS_MISSION[mode]
