"""Time for the drivers: virtual time, and the one realtime pacer (SimPy's ``rt.py`` way).

The cores never read a clock; their drivers pass ``now_s`` in. In lockstep the driver owns a
virtual clock and advances it as fast as the CPU allows. In realtime, :class:`Pacer` maps the
wall clock to virtual time, ``(wall - origin) * speedup``, and says so on stderr when its
caller falls behind. Processes that share one ``wall_origin`` (the SITL launcher hands the
same one to every process) share one virtual clock, whenever each of them started; the
origin is on the machine's monotonic clock (``time.monotonic()``), which every process shares.
"""

from __future__ import annotations

import math
import sys
import time

__all__ = ["Pacer"]


class Pacer:
    """Virtual seconds paced to the wall clock times ``speedup``."""

    def __init__(self, speedup: float = 1.0, wall_origin: float | None = None, name: str = "",
                 warn_after_s: float = 0.5, warn_every_s: float = 5.0, stream=None):
        if not (isinstance(speedup, (int, float)) and math.isfinite(speedup) and speedup > 0):
            raise ValueError(f"speedup must be a positive number, got {speedup!r}")
        self.speedup = float(speedup)
        self.wall_origin = time.monotonic() if wall_origin is None else float(wall_origin)
        self.name = name
        self._warn_after_s = warn_after_s
        self._warn_every_s = warn_every_s
        self._last_warn = -math.inf
        self._stream = stream
        self.behind_max_s = 0.0  # the most virtual time it has been behind

    def now(self) -> float:
        """Virtual seconds since the origin."""
        return (time.monotonic() - self.wall_origin) * self.speedup

    def sleep_until(self, t_s: float) -> float:
        """Sleep until virtual time ``t_s``; returns the virtual time now. Warns when
        ``t_s`` is already more than ``warn_after_s`` of virtual time in the past."""
        now = self.now()
        ahead = t_s - now
        if ahead > 0:
            time.sleep(ahead / self.speedup)
            return self.now()
        behind = -ahead
        self.behind_max_s = max(self.behind_max_s, behind)
        if behind > self._warn_after_s and time.monotonic() - self._last_warn > self._warn_every_s:
            self._last_warn = time.monotonic()
            print(f"{self.name or 'realtime'}: {behind:.1f} s behind real time x{self.speedup:g}",
                  file=self._stream or sys.stderr, flush=True)
        return now
