"""Worker processes that end with the command that started them.

A pool of :class:`concurrent.futures.ProcessPoolExecutor` workers started with
:func:`quiet_worker` ignores Ctrl-C (the terminal sends it to the whole process group; the
command stops its workers itself, with :func:`stop_pool`) and, on Linux, is killed by the kernel
when the command dies, however it dies: no worker is left behind.
"""

from __future__ import annotations

import signal
import sys
from concurrent.futures import ProcessPoolExecutor

__all__ = ["quiet_worker", "stop_pool"]

JOIN_S = 1.0   # wall seconds a terminated worker gets to end before SIGKILL


def quiet_worker() -> None:
    """A pool's initializer: Ctrl-C left to the parent, SIGTERM ends the worker, and the
    worker dies with its parent (Linux prctl PR_SET_PDEATHSIG)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited by fork
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def stop_pool(ex: ProcessPoolExecutor) -> None:
    """Stop a pool now: nothing more starts, runs under way are ended, and every worker has
    exited when this returns."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(JOIN_S)
        if p.is_alive():
            p.kill()
            p.join(JOIN_S)
