"""Worker processes that end with the command that started them.

A pool of :class:`concurrent.futures.ProcessPoolExecutor` workers started with
:func:`quiet_worker` ignores Ctrl-C (the terminal sends it to the whole process group; the
command stops its workers itself, with :func:`stop_pool`) and, on Linux, is killed by the kernel
when the command dies, however it dies: no worker is left behind.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from concurrent.futures import ProcessPoolExecutor

__all__ = ["quiet_worker", "stop_pool", "stops_held"]

JOIN_S = 1.0   # wall seconds a terminated worker gets to end before SIGKILL
STOPS = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def stops_held():
    """Ctrl-C and SIGTERM held back for the block (a worker or child being forked, its handle
    not yet kept) and taken as soon as it ends, so that whoever stops on them knows every
    process it started. A child forked meanwhile inherits the hold: it must release it
    (:func:`quiet_worker` does; so does ``sim_bridge.children.die_with_parent``)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOPS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def quiet_worker() -> None:
    """A pool's initializer: Ctrl-C left to the parent, SIGTERM ends the worker, and the
    worker dies with its parent (Linux prctl PR_SET_PDEATHSIG)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited by fork
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOPS)   # forked while its parent held them
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def stop_pool(ex: ProcessPoolExecutor) -> None:
    """Stop a pool now: nothing more starts, runs under way are ended, and every worker (and
    the pool's own thread) has ended when this returns."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    manager = getattr(ex, "_executor_manager_thread", None)   # shutdown() forgets both
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(JOIN_S)
        if p.is_alive():
            p.kill()
            p.join(JOIN_S)
    # and the pool's manager thread, which ends on seeing its workers gone: left running, it
    # races the interpreter's exit over their wake-up pipe ("Exception ignored in threading")
    if manager is not None:
        manager.join(JOIN_S)
        from concurrent.futures import process

        getattr(process, "_threads_wakeups", {}).pop(manager, None)   # nothing left for the exit to wake
