"""Agent phases as a table.

Rules:
- A target to attack pre-empts searching and escaping.
- A known threat across the way to the current goal, close enough to matter (threat
  judgment), sends the agent to AVOID, which remembers the phase it came from and goes
  back to it once the straight way to the goal is clear.
- ESCAPE (DISOMP only) starts when the agent's own sensor has added no cell to its
  coverage map for I_t steps, and ends when the unsearched cell it heads for is searched.
- An attack ends when its target is destroyed, lost from sight for too long, or claimed
  by a UAV that is closer; the agent then searches again.
"""

from __future__ import annotations

from enum import Enum

__all__ = ["Phase", "Event", "RESUME", "next_phase"]


class Phase(str, Enum):
    SEARCH = "search"
    ATTACK = "attack"
    AVOID = "avoid"
    ESCAPE = "escape"


class Event(str, Enum):
    TARGET = "target"      # a target is chosen for attack
    DONE = "done"          # the attack's target is gone
    STALLED = "stalled"    # coverage has not grown for I_t steps
    REACHED = "reached"    # the escape goal is searched
    BLOCKED = "blocked"    # a threat lies across the way and a safe path was found
    CLEAR = "clear"        # the way to the goal is clear again


RESUME = "resume"  # AVOID returns to the phase it was entered from

_TRANSITIONS: dict[tuple[Phase, Event], Phase | str] = {
    (Phase.SEARCH, Event.TARGET): Phase.ATTACK,
    (Phase.SEARCH, Event.STALLED): Phase.ESCAPE,
    (Phase.SEARCH, Event.BLOCKED): Phase.AVOID,
    (Phase.ESCAPE, Event.TARGET): Phase.ATTACK,
    (Phase.ESCAPE, Event.REACHED): Phase.SEARCH,
    (Phase.ESCAPE, Event.BLOCKED): Phase.AVOID,
    (Phase.ATTACK, Event.DONE): Phase.SEARCH,
    (Phase.ATTACK, Event.BLOCKED): Phase.AVOID,
    (Phase.AVOID, Event.CLEAR): RESUME,
    (Phase.AVOID, Event.TARGET): Phase.ATTACK,
    (Phase.AVOID, Event.DONE): Phase.SEARCH,
}


def next_phase(phase: Phase, event: Event, resume: Phase) -> Phase:
    """The phase after ``event`` in ``phase``; unchanged when the table has no entry."""
    nxt = _TRANSITIONS.get((phase, event), phase)
    return resume if nxt == RESUME else nxt
