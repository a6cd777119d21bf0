"""Flight modes as a table, with ArduPlane's custom-mode numbers.

Rules:
- The vehicle air-starts in LOITER, circling its start point, armed.
- Any mode may be selected from any other, by number (DO_SET_MODE, SET_MODE) or by what a
  command implies: a guided go-to (DO_REPOSITION with the change-mode flag, or a
  MISSION_ITEM_INT with current = 2) selects GUIDED; DO_SET_MISSION_CURRENT does not change
  the mode, as in ArduPlane.
- AUTO flies the mission from item 1 (seq 0 is home). When it runs out of items, or has
  none, it says "Mission complete, changing mode to RTL" and switches to RTL, as ArduPlane
  does.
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

def can_enter(custom_mode: int) -> bool:
    """Whether ``custom_mode`` may be entered: every flown mode may follow every other,
    AUTO with or without a mission."""
    try:
        Mode(custom_mode)
    except ValueError:
        return False
    return True
