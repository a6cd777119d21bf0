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

__all__ = ["Mode", "MODE_NAMES", "ARDUPLANE_MODES", "can_enter"]


class Mode(IntEnum):
    AUTO = 10
    RTL = 11
    LOITER = 12
    GUIDED = 15


MODE_NAMES = {m: m.name for m in Mode}
# every ArduPlane custom mode, flown here or not
ARDUPLANE_MODES = {0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FBWA", 6: "FBWB", 7: "CRUISE",
                   8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER", 13: "TAKEOFF", 14: "AVOID_ADSB", 15: "GUIDED",
                   17: "QSTABILIZE", 18: "QHOVER", 19: "QLOITER", 20: "QLAND", 21: "QRTL", 22: "QAUTOTUNE", 23: "QACRO",
                   24: "THERMAL", 25: "LOITER_ALT_QLAND"}

def can_enter(custom_mode: int) -> bool:
    """Whether ``custom_mode`` may be entered: every flown mode may follow every other,
    AUTO with or without a mission."""
    try:
        Mode(custom_mode)
    except ValueError:
        return False
    return True
