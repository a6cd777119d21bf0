"""Child processes of a run that cannot outlive it, started so that a Ctrl-C or SIGTERM
arriving while one starts is neither lost nor leaves it unknown to the run."""

from __future__ import annotations

import ctypes
import signal

from disomp_mav.pool import STOPS, stops_held

__all__ = ["die_with_parent", "stops_held"]


def die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Ask the kernel to kill this child when its parent dies (Linux prctl PR_SET_PDEATHSIG),
    and let the child take the stop signals its parent held back while starting it."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except OSError:
        pass
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOPS)
