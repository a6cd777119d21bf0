"""Progress of a long command: tqdm's bar on a terminal, and elsewhere (a log, a pipe, CI) a
line every few wall seconds with how far, how fast and how long still to go."""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


class Progress:
    """``total`` units of work (steps, runs) named ``desc``. On a terminal (``tty``, default:
    whether ``file`` is one) a tqdm bar; otherwise, every ``every_s`` wall seconds, one line:
    ``desc: 120/500 steps (24%), 960 s simulated, x42, about 9 s left`` (the simulated time and
    the speed-up where ``step_s``, the simulated seconds of one unit, is given)."""

    def __init__(self, total: int, desc: str, unit: str = "step", step_s: float | None = None, file=None,
                 tty: bool | None = None, every_s: float = 5.0, clock=time.monotonic):
        self.total, self.desc, self.unit, self.step_s = total, desc, unit, step_s
        self.file = file or sys.stderr
        self.every_s, self.clock = every_s, clock
        self.n = 0
        self.postfix = ""
        self._t0 = clock()
        self._next = self._t0 + every_s
        self._bar = None
        if tty if tty is not None else getattr(self.file, "isatty", lambda: False)():
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=unit, desc=desc, leave=False, file=self.file)

    def update_to(self, n: int, postfix: str | None = None) -> None:
        """The work done so far is ``n`` units; ``postfix`` a few words shown beside it."""
        n = max(self.n, min(int(n), self.total))
        if postfix is not None:
            self.postfix = postfix
        if self._bar is not None:
            if n > self.n:
                self._bar.update(n - self.n)
            if postfix is not None:
                self._bar.set_postfix_str(postfix)
            self.n = n
            return
        self.n = n
        now = self.clock()
        if now >= self._next:
            self._next = now + self.every_s
            print(self.line(now), file=self.file, flush=True)

    def line(self, now: float | None = None) -> str:
        """What the line off a terminal says now."""
        wall = max(1e-9, (self.clock() if now is None else now) - self._t0)
        pct = 100.0 * self.n / self.total if self.total else 100.0
        parts = [f"{self.desc}: {self.n}/{self.total} {self.unit}s ({pct:.0f}%)"]
        if self.step_s:
            parts.append(f"{self.n * self.step_s:.0f} s simulated, x{self.n * self.step_s / wall:.0f}")
        if 0 < self.n < self.total:
            parts.append(f"about {wall * (self.total - self.n) / self.n:.0f} s left")
        if self.postfix:
            parts.append(self.postfix)
        return ", ".join(parts)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
