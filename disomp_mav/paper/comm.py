"""Communication module: the messages UAVs exchange, the kinematic link, and Eq. 14.

What an agent knows of another UAV is only what arrived here. In the kinematic
simulator :class:`CommChannel` is the link model (range, loss, delay); in SITL the MAVLink
router takes its place and the same messages travel as MAVLink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..scenario import CommParams

__all__ = [
    "StateReport",
    "StepIntent",
    "TargetClaim",
    "TargetDestroyed",
    "Message",
    "CommChannel",
    "Neighbour",
    "NeighbourTable",
]


@dataclass(frozen=True)
class StateReport:
    """Eq. 13: a UAV's position and heading at ``step``.

    In the kinematic simulator ``step`` is a whole step; in SITL a report is a neighbour's
    telemetry (GLOBAL_POSITION_INT) and ``step`` the fraction of steps at which it was
    sampled, so Eq. 14 moves it on by exactly the time it is old.
    """

    uav: int
    step: float
    x_m: float
    y_m: float
    heading_deg: float


@dataclass(frozen=True)
class StepIntent:
    """``uav``, at its position of ``step``, has committed to fly to (x, y) by ``step + 1``.

    Sent in the UAV's decision slot; UAVs whose slot comes later in the same step hear
    it before they decide (when the link has no delay), as in a slotted (TDMA) schedule.
    """

    uav: int
    step: int
    x_m: float
    y_m: float
    heading_deg: float


@dataclass(frozen=True)
class TargetClaim:
    """``uav`` attacks ``target``; ``cost_m`` (its distance) decides between two claims."""

    uav: int
    step: int
    target: int
    cost_m: float


@dataclass(frozen=True)
class TargetDestroyed:
    """``uav`` destroyed ``target`` at ``step``."""

    uav: int
    step: int
    target: int


Message = StateReport | StepIntent | TargetClaim | TargetDestroyed


class CommChannel:
    """Delivers each message to every other flying UAV, subject to the link model.

    Range is judged between sender and receiver positions at the send step; loss is
    independent per receiver; every message arrives ``delay_steps`` steps after it was
    sent (the next decision at the earliest; default: the parameters' ``delay_steps``).
    Randomness comes from the generator passed in, so a run is reproducible for a seed.
    """

    def __init__(self, params: CommParams, rng: np.random.Generator, delay_steps: int | None = None):
        self.params = params
        self.delay_steps = params.delay_steps if delay_steps is None else delay_steps
        self._rng = rng
        self._queue: dict[int, dict[int, list[Message]]] = {}
        self.sent = 0
        self.delivered = 0
        self.lost = 0
        self.out_of_range = 0

    def send(
        self,
        step: int,
        sender: int,
        messages: list[Message],
        positions: dict[int, tuple[float, float]],
        same_step: bool = False,
    ) -> None:
        """Queue ``messages`` from ``sender`` to every other UAV in ``positions``.

        A message arrives ``delay_steps`` after the step it was sent in, at the next
        decision; with ``same_step`` (a message sent in a decision slot) it may arrive
        within the step it was sent in, for the slots that follow.
        """
        if not messages:
            return
        sx, sy = positions[sender]
        due = self._queue.setdefault(step + (0 if same_step else 1) + self.delay_steps, {})
        for receiver, (rx, ry) in positions.items():
            if receiver == sender:
                continue
            self.sent += len(messages)
            if math.hypot(rx - sx, ry - sy) > self.params.range_m:
                self.out_of_range += len(messages)
                continue
            if self.params.loss_prob > 0.0:
                kept = [m for m, u in zip(messages, self._rng.random(len(messages))) if u >= self.params.loss_prob]
                self.lost += len(messages) - len(kept)
            else:
                kept = messages
            if kept:
                due.setdefault(receiver, []).extend(kept)
                self.delivered += len(kept)

    def deliver(self, step: int) -> dict[int, list[Message]]:
        """Messages that arrive at ``step``, keyed by receiver."""
        return self._queue.pop(step, {})


@dataclass(frozen=True)
class Neighbour:
    """What an agent believes of another UAV at the current step."""

    uav: int
    x_m: float
    y_m: float
    heading_deg: float
    age_steps: float
    next_xy: tuple[float, float] | None = None  # its committed position at the next step, if heard
    next_heading_deg: float | None = None
    # where it is now, exactly, when its committed step for now was heard but no report as
    # new: the safety filter's start (the search keeps Eq. 14's x_m, y_m)
    now_xy: tuple[float, float] | None = None
    now_heading_deg: float | None = None


class NeighbourTable:
    """Latest report of each other UAV, and its prediction to the present (Eq. 14)."""

    def __init__(self, step_m: float, timeout_steps: int):
        self._step_m = step_m
        self._timeout = timeout_steps
        self._latest: dict[int, StateReport] = {}
        self._intents: dict[int, StepIntent] = {}

    def intend(self, intent: StepIntent) -> None:
        """Remember a neighbour's committed next step."""
        self._intents[intent.uav] = intent

    def update(self, report: StateReport) -> bool:
        """Keep ``report`` if it is newer than what is known; True when it was."""
        old = self._latest.get(report.uav)
        if old is not None and old.step >= report.step:
            return False
        self._latest[report.uav] = report
        return True

    def predicted(self, step: int) -> list[Neighbour]:
        """Every neighbour heard within the timeout, dead-reckoned to ``step``.

        Eq. 14: a report from step k_j < k is moved (k - k_j) steps of length d along its
        heading; a fresh report is used as it is. A neighbour whose committed next step for
        ``step`` has been heard is known exactly: from its fresh report, or, when the report
        is older, from the start of that step (its end less one step along its course).
        A committed step for ``step`` heard late (sent in the previous step) is newer than
        a report older than its start: it is kept as ``now_xy`` beside the Eq. 14
        prediction.
        """
        out = []
        for uav in sorted(self._latest):
            r = self._latest[uav]
            age = step - r.step
            if age > self._timeout:
                continue
            intent = self._intents.get(uav)
            if intent is not None and intent.step == step:
                if age == 0:
                    out.append(Neighbour(uav, r.x_m, r.y_m, r.heading_deg, 0, (intent.x_m, intent.y_m), intent.heading_deg))
                else:
                    hi = math.radians(intent.heading_deg)
                    sx, sy = intent.x_m - self._step_m * math.cos(hi), intent.y_m - self._step_m * math.sin(hi)
                    out.append(Neighbour(uav, sx, sy, intent.heading_deg, 0, (intent.x_m, intent.y_m), intent.heading_deg))
                continue
            h = math.radians(r.heading_deg)
            ahead = max(age, 0) * self._step_m
            now = (intent.x_m, intent.y_m) if intent is not None and intent.step == step - 1 and r.step <= intent.step else None
            out.append(Neighbour(uav, r.x_m + ahead * math.cos(h), r.y_m + ahead * math.sin(h), r.heading_deg, age,
                                 now_xy=now, now_heading_deg=intent.heading_deg if now else None))
        return out
